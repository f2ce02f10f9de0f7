/* paths.h: no command writes over a file it reads. Each command that writes
 * files names its inputs and outputs before it starts; an output that is one
 * of the inputs (the same file by device and inode, so another spelling, a
 * symlink or a hard link is caught too) is refused with a message. */
#ifndef TRIAD_PATHS_H
#define TRIAD_PATHS_H

/* Whether a and b name one existing file. */
int paths_same_file(const char *a, const char *b);

/* 0 when no output (n_out paths; NULL entries skipped) is one of the inputs
 * (n_in, likewise); else -1 with *errmsg (caller frees), e.g. "refusing to
 * write big1m.csv: it is the input big1m.csv (choose another --out)". what
 * names the option that chose the output, e.g. "--out". */
int paths_check_outputs(const char *const *inputs, int n_in, const char *const *outputs,
                        int n_out, const char *what, char **errmsg);

#endif
