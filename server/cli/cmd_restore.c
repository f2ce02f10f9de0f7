/* cmd_restore.c: `triad restore BACKUP.db DATABASE.db [--force]`.
 * Puts a backup (from GET /api/v1/admin/export/backup.db) back in place with
 * the sqlite3_backup API after checking its integrity and schema version.
 * The server must be stopped: a database a running server holds is refused. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "backup.h"
#include "commands.h"

#include "migrations.h"
#include "paths.h"

/* The newest schema version this build knows (its last migration): a backup
 * from a newer triad is refused, an older one is migrated by `triad serve`. */
static int newest_schema(void)
{
    int v = 0;
    for (const Migration *m = migrations; m->name; m++)
        v = m->version;
    return v;
}

int cmd_restore(int argc, char **argv)
{
    const char *paths[2] = {NULL, NULL};
    int npaths = 0, force = 0, version = 0;
    char *err = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--force"))
            force = 1;
        else if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            printf("usage: triad restore BACKUP.db DATABASE.db [--force]\n"
                   "  Checks BACKUP.db (integrity, schema version) and copies it to DATABASE.db.\n"
                   "  Stop the server first; --force overwrites an existing DATABASE.db.\n");
            return 0;
        } else if (argv[i][0] == '-' || npaths == 2) {
            fprintf(stderr, "triad restore: unexpected argument '%s'\n", argv[i]);
            fprintf(stderr, "usage: triad restore BACKUP.db DATABASE.db [--force]\n");
            return 2;
        } else
            paths[npaths++] = argv[i];
    }
    if (npaths != 2) {
        fprintf(stderr, "usage: triad restore BACKUP.db DATABASE.db [--force]\n");
        return 2;
    }
    if (paths_check_outputs(paths, 1, paths + 1, 1, "DATABASE.db", &err) < 0 ||
        backup_check(paths[0], newest_schema(), &version, &err) < 0 ||
        backup_restore(paths[0], paths[1], newest_schema(), force, &err) < 0) {
        fprintf(stderr, "triad restore: %s\n", err);
        free(err);
        return 1;
    }
    printf("restored %s (schema version %d) to %s\n", paths[0], version, paths[1]);
    return 0;
}
