/* backup.h: online backups of the SQLite database (sqlite3_backup API) and
 * restoring one. Used by the admin backup download and `triad restore`. */
#ifndef TRIAD_BACKUP_H
#define TRIAD_BACKUP_H

/* Copy the database at `db_path` (borrowed), which a running server may be
 * writing, into a new self-contained file at `dest_path` (borrowed; created
 * or truncated). It reads through its own read-only connection, so in WAL
 * mode writers are not blocked; the copy is one consistent snapshot and is
 * left in rollback-journal mode so the single file is the whole database.
 * Returns 0, or -1 with *errmsg set (caller frees). */
int backup_to_file(const char *db_path, const char *dest_path, char **errmsg);

/* Check that `path` (borrowed) is a usable triad backup: it opens, PRAGMA
 * integrity_check says ok, and PRAGMA user_version (the schema version) is in
 * 1..max_version (max_version <= 0: no upper bound). *version receives the
 * schema version (may be NULL). Returns 0, or -1 with *errmsg set. */
int backup_check(const char *path, int max_version, int *version, char **errmsg);

/* Restore `backup_path` over `db_path` (both borrowed) with sqlite3_backup,
 * after backup_check. An existing db_path is only overwritten when `force`
 * is set. It refuses (without writing) when another process holds db_path
 * open, as a running `triad serve` does: the restore takes an exclusive lock
 * on db_path first and gives up at once if it cannot. Returns 0, or -1 with
 * *errmsg set (caller frees). */
int backup_restore(const char *backup_path, const char *db_path, int max_version, int force,
                   char **errmsg);

#endif
