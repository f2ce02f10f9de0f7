/* protocol.c: decisions of the participant state machine (paper §4). */
#include "protocol.h"

#include <string.h>

static const char *const phase_names[] = {"training", "experiment", "done"};
static const char *const outcome_names[] = {NULL, "accepted", "rejected_training",
                                            "rejected_validation", "abandoned"};
static const char *const slot_names[] = {"training", "test", "validation"};

const char *phase_name(Phase p) { return (unsigned)p < 3 ? phase_names[p] : "?"; }
const char *outcome_name(Outcome o) { return (unsigned)o < 5 ? outcome_names[o] : NULL; }
const char *slot_name(SlotKind k) { return (unsigned)k < 3 ? slot_names[k] : "?"; }

static int find(const char *const *names, int n, const char *s)
{
    for (int i = 0; s && i < n; i++)
        if (names[i] && !strcmp(names[i], s))
            return i;
    return -1;
}

int phase_from_name(const char *s) { return find(phase_names, 3, s); }
int outcome_from_name(const char *s) { return find(outcome_names, 5, s); }
int slot_from_name(const char *s) { return find(slot_names, 3, s); }

int protocol_plan_experiment(Xrng *rng, int n_test, int n_val, SlotKind *kinds)
{
    int n = n_test + n_val;
    if (n_test < 0 || n_val < 0 || n_val > n_test)
        return -1;
    for (int i = 0; i < n; i++)
        kinds[i] = i < n_test ? SLOT_TEST : SLOT_VALIDATION;
    for (int i = n - 1; i > 0; i--) {
        int j = (int)xrng_below_exact(rng, (uint64_t)i + 1);
        SlotKind t = kinds[i];
        kinds[i] = kinds[j];
        kinds[j] = t;
    }
    /* Repair: a validation slot with too few earlier tests swaps with the
     * next test slot. Each swap moves one test earlier, so this terminates,
     * and since n_val <= n_test a test slot is always found. */
    int tests = 0, vals = 0;
    for (int i = 0; i < n; i++) {
        if (kinds[i] == SLOT_VALIDATION && tests < vals + 1) {
            int j = i + 1;
            while (j < n && kinds[j] != SLOT_TEST)
                j++;
            if (j == n)
                return -1; /* unreachable when n_val <= n_test */
            kinds[j] = SLOT_VALIDATION;
            kinds[i] = SLOT_TEST;
        }
        if (kinds[i] == SLOT_TEST)
            tests++;
        else
            vals++;
    }
    return 0;
}

void protocol_random_order(Xrng *rng, int perm[3])
{
    perm[0] = 0;
    perm[1] = 1;
    perm[2] = 2;
    xrng_shuffle_int(rng, perm, 3);
}

void protocol_validation_order(Xrng *rng, const int shown[3], int out[3])
{
    int shift = 1 + (int)xrng_below_exact(rng, 2);
    for (int i = 0; i < 3; i++)
        out[i] = shown[(i + shift) % 3];
}

int protocol_check_pair(long p, long q)
{
    return (p >= 0 && p <= 2 && q >= 0 && q <= 2 && p != q) ? 0 : -1;
}

int protocol_same_pair(const int a[3], int pa, int pb, const int b[3], int qa, int qb)
{
    int x = a[pa], y = a[pb], u = b[qa], v = b[qb];
    return (x == u && y == v) || (x == v && y == u);
}

int protocol_training_correct(int pa, int pb, int ca, int cb)
{
    return (pa == ca && pb == cb) || (pa == cb && pb == ca);
}

Phase protocol_next_phase(const ProtocolConfig *p, int n_training, int n_total, int answered,
                          int training_errors, Outcome *outcome)
{
    *outcome = OUTCOME_NONE;
    if (answered <= n_training && training_errors > p->training_max_errors) {
        *outcome = OUTCOME_REJECTED_TRAINING; /* never served an experiment trial */
        return PHASE_DONE;
    }
    if (answered < n_training)
        return PHASE_TRAINING;
    if (answered < n_total)
        return PHASE_EXPERIMENT;
    return PHASE_DONE;
}

Outcome protocol_final_outcome(const ProtocolConfig *p, int n_val, int n_consistent,
                               double *consistency)
{
    double c = n_val > 0 ? (double)n_consistent / n_val : 1.0;
    if (consistency)
        *consistency = c;
    /* A small epsilon so that 8/10 passes a 0.8 threshold despite rounding. */
    return c + 1e-12 >= p->validation_min_consistency ? OUTCOME_ACCEPTED
                                                      : OUTCOME_REJECTED_VALIDATION;
}
