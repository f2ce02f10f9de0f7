/* commands.h: entry points of the `triad` subcommands (one cmd_*.c each).
 * Each takes the argv that starts at the subcommand name and returns the
 * process exit status: 0 ok, 1 failure, 2 usage error. */
#ifndef TRIAD_COMMANDS_H
#define TRIAD_COMMANDS_H

/* triad serve CONFIG: run the experiment server (cmd_serve.c). */
int cmd_serve(int argc, char **argv);

/* triad simulate URL --workers N ...: a simulated crowd (cmd_simulate.c). */
int cmd_simulate(int argc, char **argv);

/* cmd_fit.c: embedding, λ cross-validation, held-out agreement */
int cmd_fit(int argc, char **argv);
int cmd_cv(int argc, char **argv);
int cmd_eval(int argc, char **argv);
int cmd_plot(int argc, char **argv); /* cmd_plot.c: figures */

/* triad stimuli SRC_DIR DST_DIR ...: achromatic stimulus PNGs (cmd_stimuli.c). */
int cmd_stimuli(int argc, char **argv);

int cmd_mturk(int argc, char **argv);   /* cmd_mturk.c: triad mturk question */
int cmd_restore(int argc, char **argv); /* cmd_restore.c: triad restore BACKUP DB */
int cmd_import(int argc, char **argv);  /* cmd_import.c: triad import CONFIG FILE */
int cmd_match_simulate(int argc, char **argv); /* cmd_match_simulate.c */
int cmd_init(int argc, char **argv);    /* cmd_init.c: triad init DIR --stimuli IMAGE... */
int cmd_reconcile(int argc, char **argv); /* cmd_reconcile.c: triad reconcile CONFIG FILE */

int cmd_space(int argc, char **argv);   /* cmd_space.c: triad space strips|image|brdf|info|serve */

#endif
