/* commands.h: entry points of the `triad` subcommands (one cmd_*.c each).
 * Each takes the argv that starts at the subcommand name and returns the
 * process exit status: 0 ok, 1 failure, 2 usage error. */
#ifndef TRIAD_COMMANDS_H
#define TRIAD_COMMANDS_H

/* triad simulate URL --workers N ...: a simulated crowd (cmd_simulate.c). */
int cmd_simulate(int argc, char **argv);

#endif
