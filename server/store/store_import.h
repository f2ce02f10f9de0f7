/* store_import.h: standard triplet data added to a study's database
 * (`triad import`, table imported_triplets). */
#ifndef TRIAD_STORE_IMPORT_H
#define TRIAD_STORE_IMPORT_H

#include "import.h"
#include "store.h"

/* Inserts rows[n] (borrowed) under source and format in one transaction;
 * a row already there (same source and line) is ignored. *added = the rows
 * new to the table. 0, or -1 + *errmsg (nothing added). */
int store_import_rows(Store *s, const char *source, const char *format, const ImportRow *rows,
                      int n, int *added, char **errmsg);

#endif
