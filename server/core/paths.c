/* paths.c: outputs that would overwrite inputs (paths.h). */
#include "paths.h"

#include <sys/stat.h>

#include "util.h"

int paths_same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    return a && b && stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev &&
           sa.st_ino == sb.st_ino;
}

int paths_check_outputs(const char *const *inputs, int n_in, const char *const *outputs,
                        int n_out, const char *what, char **errmsg)
{
    for (int o = 0; o < n_out; o++)
        for (int i = 0; i < n_in; i++)
            if (outputs[o] && inputs[i] && paths_same_file(outputs[o], inputs[i])) {
                set_err(errmsg, "refusing to write %s: it is the input %s (choose another %s)",
                        outputs[o], inputs[i], what);
                return -1;
            }
    return 0;
}
