/* wire_images.h: the stimulus images as they go on the wire.
 *
 * Participants never see a stimulus's file name: each trial's images are
 * fetched from opaque per-trial, per-position URLs
 * (api/v1/sessions/{s}/trials/{t}/images/{p}, handlers_wire.c). So that equal
 * bytes do not betray equal stimuli either, each stimulus can be served as one
 * of K variants (protocol.image_variants) that differ imperceptibly in the
 * pixels: ±1 (of 255) on one channel of about 1 pixel in 64, at positions
 * drawn from a per-server random key. The variant of each image of a trial is
 * a keyed hash of (session salt, trial, position), constrained so that
 *   - two positions of one trial showing the same stimulus (training pairs)
 *     get different variants, and
 *   - a validation repeat shows each stimulus in a different variant than its
 *     original trial did,
 * so neither a training pair nor a repeat can be found by comparing bytes.
 * With protocol.image_padding (default), all variants of all stimuli are
 * padded to one length (a private ancillary PNG chunk of zeros), so neither
 * can they by Content-Length.
 * K = 0 serves every stimulus file's own bytes (no variants).
 *
 * Variants are PNG, encoded at start-up and kept in memory (read-only after
 * wire_images_load, so threads share them without a lock).
 */
#ifndef TRIAD_WIRE_IMAGES_H
#define TRIAD_WIRE_IMAGES_H

#include <stddef.h>
#include <stdint.h>

#include <jansson.h>

#include "config.h"

typedef struct WireImages WireImages;

/* Loads every stimulus of cfg (borrowed): with cfg->protocol.image_variants
 * = K > 0, decodes each PNG and encodes its K variants; with K = 0, reads the
 * files as they are. Returns the set (free with wire_images_free), or NULL
 * with *errmsg set (the caller frees), naming the stimulus. */
WireImages *wire_images_load(const Config *cfg, char **errmsg);

/* Frees w; NULL is fine. */
void wire_images_free(WireImages *w);

/* The number of variants per stimulus (K, at least 1: K = 0 keeps one, the file). */
int wire_images_variants(const WireImages *w);

/* The bytes of stimulus stim in variant v (borrowed, valid until
 * wire_images_free) and their media type; NULL when out of range. */
const unsigned char *wire_images_get(const WireImages *w, int stim, int variant, size_t *len,
                                     const char **content_type);

/* The same for the stimulus's double-resolution image (stimuli[].image_2x); the 1x bytes when it has none. */
const unsigned char *wire_images_get_2x(const WireImages *w, int stim, int variant, size_t *len,
                                        const char **content_type);

/* Total bytes held by all variants. */
size_t wire_images_bytes(const WireImages *w);

/* The variants of the three images of one trial, into out[3].
 *   salt     the session's secret salt (never sent to the client);
 *   trial    the trial's row id; shown[3] its stimuli;
 *   orig_trial, orig_shown[3]: for a validation repeat, the original trial's
 *            row id and stimuli (orig_trial = 0 for other trials).
 * Deterministic: a re-fetch gets the same bytes. K = 1 gives all 0. */
void wire_trial_variants(int K, int64_t salt, int64_t trial, const int shown[3],
                         int64_t orig_trial, const int orig_shown[3], int out[3]);

/* The opaque URL of position pos of a trial, relative to the page (so it also
 * works under a path prefix): "api/v1/sessions/TOKEN/trials/TRIAL/images/POS".
 * A new JSON string, or NULL without memory. */
json_t *wire_image_url(const char *token, const char *trial_public_id, int pos);

/* The URL of its double-resolution image: the same with "@2x" after pos. */
json_t *wire_image_url_2x(const char *token, const char *trial_public_id, int pos);

#endif
