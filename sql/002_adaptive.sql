-- 002_adaptive.sql: the adaptive selector's fits (paper §4). One row per
-- GNMDS refit: kind 'batch' is the fit that chose batch `batch` (its
-- per-triplet information gain is batch_triplets.score, its light metrics
-- batches.metrics); kind 'final' is the fit on all accepted responses when
-- the experiment converged (`batch` = the last complete batch).
-- Matrices are JSON arrays of rows; stimulus i is the config's i-th stimulus.
CREATE TABLE embeddings (
    id          INTEGER PRIMARY KEY,
    kind        TEXT    NOT NULL CHECK (kind IN ('batch', 'final')),
    batch       INTEGER NOT NULL CHECK (batch >= 1),
    created_at  INTEGER NOT NULL,           -- ms since the epoch
    responses   INTEGER NOT NULL,           -- accepted responses fitted
    n           INTEGER NOT NULL CHECK (n >= 3),
    dims        INTEGER NOT NULL CHECK (dims >= 1),
    lambda      REAL    NOT NULL,
    objective   REAL    NOT NULL,
    noise_model TEXT    NOT NULL,           -- 'softmax' (τ) or 'crowd_kernel' (δ)
    noise       REAL    NOT NULL,           -- the fitted τ or δ
    mean_ig     REAL,                       -- bits; mean over the chosen batch (NULL: none chosen)
    K           TEXT    NOT NULL,           -- n x n Gram matrix
    X           TEXT    NOT NULL,           -- n x dims embedding, X = U Σ^½ (Eq. 9)
    eigenvalues TEXT    NOT NULL,           -- n eigenvalues of K, decreasing
    metrics     TEXT    NOT NULL,           -- JSON object: every figure of the step, durations
    UNIQUE (kind, batch)                    -- a redo after a restart replaces its row;
                                            -- serves: lookups by kind in batch order
);
