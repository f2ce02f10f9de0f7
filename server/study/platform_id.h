/* platform_id.h: participant ids in the form their platform defines, so that
 * one person is one id however the link or a file spells it.
 *   mturk     WorkerId, AssignmentId, HITId: upper-case letters and digits;
 *             any lower-case letter is upper-cased.
 *   prolific  PROLIFIC_PID, SESSION_ID, STUDY_ID: 24 hexadecimal digits,
 *             lower-case; an id of that shape is lower-cased (others, e.g. a
 *             test id typed by hand, are kept as given).
 * Other platforms (kiosk, none, or none named) keep their ids as given: they
 * are the researcher's own. Both session start and `triad reconcile` use it. */
#ifndef TRIAD_PLATFORM_ID_H
#define TRIAD_PLATFORM_ID_H

#include <stddef.h>

/* Copies id (borrowed) into out (cap bytes, truncating) in platform's form;
 * platform is "mturk", "prolific", anything else or NULL. Returns out. */
char *platform_id_normalise(const char *platform, const char *id, char *out, size_t cap);

#endif
