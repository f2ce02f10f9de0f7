/* match_export.h: the matching study's analysis as JSON and its CSV exports
 *: turns the store's dump (match_store_dump) into the records of
 * analysis/match_stats.h, runs the statistics, and formats the results.
 * No SQL and no HTTP, so the tests call it directly. */
#ifndef TRIAD_MATCH_EXPORT_H
#define TRIAD_MATCH_EXPORT_H

#include <jansson.h>
#include <stddef.h>

#include "match_stats.h"

/* The analysis of dump (borrowed) in the space sp (borrowed; render may be
 * NULL, then the image metrics are null): {dims, conditions, tasks,
 * trials: [dump's trial fields without ops + time_s, space_dist, param_mse,
 * image_mse, cuberoot, n_grid, n_slider, n_undo, n_redo, grid_share],
 * summary: [{task, condition, metric, n, mean, sd, se}],
 * tests: [{task, metric, a, b, n, mean_a, mean_b, mean_diff, t, df, p_t,
 * w_plus, n_nonzero, p_w, exact}], grid_use: [{task, n, mean_share, t, p_t,
 * w_plus, p_w, exact}] (grid vs slider operations in condition 1), and with
 * curves > 0: curves: [{participant, task, condition, t_s: [...], space_dist:
 * [...], cuberoot: [...]}]} (curves 1: cuberoot all null, no image is
 * rendered per operation; 2: both, an image per operation). Only task trials of sessions that finished
 * them enter the statistics; training is listed, never analysed.
 * *out is the caller's. 0 or -1 + *errmsg. */
int match_analysis_json(const MatchMetricSpace *sp, json_t *dump, int curves, json_t **out,
                        char **errmsg);

/* One row per trial of the analysis (the fields above; points as
 * space-separated coordinates), CRLF CSV with a header. *csv is the caller's. */
int match_trials_csv(json_t *analysis, char **csv, size_t *len, char **errmsg);

/* One row per operation of the dump: participant, worker_id, trial, idx, kind,
 * task, condition, seq, type, axis, col, step, client_ms, server_ms, t_ms
 * (server time since the trial started), then x0..x{d-1}. */
int match_ops_csv(json_t *dump, char **csv, size_t *len, char **errmsg);

#endif
