/* match_protocol.h: the decisions of the matching study's participant
 * protocol that need no database (paper §7.2): the phases, and the
 * counterbalanced order of the tasks × conditions (a balanced Latin square). */
#ifndef TRIAD_MATCH_PROTOCOL_H
#define TRIAD_MATCH_PROTOCOL_H

typedef enum {
    MPHASE_INTRO,    /* the mandatory introduction */
    MPHASE_TRAINING, /* the training trial: free play until the participant is ready */
    MPHASE_TASKS,    /* the tasks × conditions, no time limit */
    MPHASE_REVIEW,   /* result and target side by side, a 1-5 rating each */
    MPHASE_DONE
} MatchPhase;

/* "intro", "training", "tasks", "review", "done"; and back (-1 if none). */
const char *match_phase_name(MatchPhase p);
int match_phase_from_name(const char *s);

/* The number of rows of the balanced Latin square of order n: n when n is
 * even (a Williams square), 2n when n is odd (the square and its mirror). */
int match_latin_rows(int n);

/* Row `row` (any value >= 0, taken modulo match_latin_rows(n)) of the
 * balanced Latin square of order n >= 1 into order[n]: a permutation of
 * 0..n-1 in which, over all rows, each item appears once in each position
 * and (n even) each item follows each other item exactly once. */
void match_latin_order(int n, int row, int *order);

#endif
