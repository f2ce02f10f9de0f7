/* match_protocol.c: phases and the balanced Latin square of the matching study. */
#include "match_protocol.h"

#include <string.h>

static const char *const phase_names[] = {"intro", "training", "tasks", "review", "done"};

const char *match_phase_name(MatchPhase p)
{
    return (int)p >= 0 && p <= MPHASE_DONE ? phase_names[p] : "?";
}

int match_phase_from_name(const char *s)
{
    for (int i = 0; s && i <= MPHASE_DONE; i++)
        if (!strcmp(s, phase_names[i]))
            return i;
    return -1;
}

int match_latin_rows(int n) { return n % 2 ? 2 * n : n; }

void match_latin_order(int n, int row, int *order)
{
    int rows = match_latin_rows(n);
    row %= rows;
    int mirror = row >= n;
    row %= n;
    /* Williams: the first row is 0, 1, n-1, 2, n-2, ...; row r adds r mod n. */
    for (int j = 0; j < n; j++) {
        int base = j == 0 ? 0 : (j % 2 ? (j + 1) / 2 : n - j / 2);
        order[mirror ? n - 1 - j : j] = (base + row) % n;
    }
}
