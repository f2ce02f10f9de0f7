/* protocol.h: the participant protocol of paper §4 as pure functions.
 *
 * A session is training -> experiment -> done. Training trials come first; more
 * than training_max_errors wrong answers end it as rejected_training. The
 * experiment mixes test_trials test triplets with validation_trials repeats of
 * earlier test triplets (each after its original, images in a new order). At the
 * end, validation consistency below validation_min_consistency gives
 * rejected_validation, otherwise accepted. No I/O here: the store persists what
 * these functions decide, and tests/test_protocol.c checks them directly.
 */
#ifndef TRIAD_PROTOCOL_H
#define TRIAD_PROTOCOL_H

#include "config.h"
#include "util.h"

typedef enum { PHASE_TRAINING = 0, PHASE_EXPERIMENT = 1, PHASE_DONE = 2 } Phase;

typedef enum {
    OUTCOME_NONE = 0, /* not finished */
    OUTCOME_ACCEPTED,
    OUTCOME_REJECTED_TRAINING,
    OUTCOME_REJECTED_VALIDATION,
    OUTCOME_ABANDONED,
} Outcome;

typedef enum { SLOT_TRAINING = 0, SLOT_TEST = 1, SLOT_VALIDATION = 2 } SlotKind;

const char *phase_name(Phase p);     /* "training", "experiment", "done" */
const char *outcome_name(Outcome o); /* "accepted", ...; NULL for OUTCOME_NONE */
const char *slot_name(SlotKind k);   /* "training", "test", "validation" */
int phase_from_name(const char *s);  /* -1 if unknown */
int outcome_from_name(const char *s);
int slot_from_name(const char *s);

/* Plans the experiment part of a session: writes n_test SLOT_TEST and n_val
 * SLOT_VALIDATION entries into kinds[n_test + n_val] (the caller's array) in a
 * random order in which, at every validation slot, the number of earlier test
 * slots is at least the number of validation slots so far (so each validation
 * can repeat a distinct earlier test triplet) and no validation slot comes
 * first. Returns 0, or -1 if n_val > n_test or n_test < 1 with n_val > 0. */
int protocol_plan_experiment(Xrng *rng, int n_test, int n_val, SlotKind *kinds);

/* A uniformly random permutation of {0, 1, 2} into perm. */
void protocol_random_order(Xrng *rng, int perm[3]);

/* The display order of a validation repeat: the original order shown[3]
 * (stimulus indices) cyclically shifted by 1 or 2 at random, so every image
 * moves to a new position and a participant who always clicks the same
 * positions does not look consistent. */
void protocol_validation_order(Xrng *rng, const int shown[3], int out[3]);

/* Checks an answer's positions: p, q in 0..2 and distinct. Returns 0 or -1. */
int protocol_check_pair(long p, long q);

/* Whether the pair chosen at positions (pa, pb) of display a[3] and at (qa, qb)
 * of display b[3] are the same two stimuli (compared by stimulus, not position). */
int protocol_same_pair(const int a[3], int pa, int pb, const int b[3], int qa, int qb);

/* Whether a training answer (positions pa, pb) matches the correct positions. */
int protocol_training_correct(int pa, int pb, int ca, int cb);

/* The session's phase after an answer. n_training: training trials planned;
 * answered: trials answered so far (this one included); n_total: all trials;
 * training_errors: wrong training answers so far (this one included).
 * Sets *outcome for PHASE_DONE, except that a finished experiment returns
 * PHASE_DONE with OUTCOME_NONE: the caller then applies protocol_final_outcome. */
Phase protocol_next_phase(const ProtocolConfig *p, int n_training, int n_total, int answered,
                          int training_errors, Outcome *outcome);

/* The outcome of a finished experiment with n_val validation trials of which
 * n_consistent were consistent. Writes the consistency (1 if n_val is 0) to
 * *consistency when non-NULL. */
Outcome protocol_final_outcome(const ProtocolConfig *p, int n_val, int n_consistent,
                               double *consistency);

#endif
