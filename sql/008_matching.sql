-- 008_matching.sql: the appearance-matching study (paper §7.2).
-- A matching participant is a row of `sessions` (001), so that platforms,
-- completion codes, the participants and assignments exports and the sweep
-- work as for triplet studies; these tables hold what is particular to it.
-- Times are integer ms since the epoch (server clock) unless named client_ms.
-- Points are JSON arrays of numbers (coordinates in the perceptual space).

-- One row per matching session: where it is in the protocol
-- intro -> training -> tasks -> review -> done.
CREATE TABLE match_sessions (
    session      INTEGER PRIMARY KEY REFERENCES sessions(id),
    phase        TEXT    NOT NULL CHECK (phase IN ('intro', 'training', 'tasks', 'review', 'done')),
    participant  INTEGER NOT NULL CHECK (participant >= 0), -- 0, 1, 2... in start order: the Latin square row
    dims         INTEGER NOT NULL CHECK (dims >= 1),        -- dimensions of the space at start
    intro_done_at INTEGER,                                   -- introduction acknowledged
    UNIQUE (participant)
);

-- Every trial: the training trial (idx 0) and the tasks x conditions, in the
-- participant's counterbalanced order.
CREATE TABLE match_trials (
    id           INTEGER PRIMARY KEY,
    session      INTEGER NOT NULL REFERENCES sessions(id),
    idx          INTEGER NOT NULL CHECK (idx >= 0),          -- order of presentation
    public_id    TEXT    NOT NULL,
    kind         TEXT    NOT NULL CHECK (kind IN ('training', 'task')),
    task         TEXT    NOT NULL,                           -- task id from the config
    task_idx     INTEGER NOT NULL,                           -- its position (-1 = training)
    condition    INTEGER NOT NULL CHECK (condition IN (1, 3)), -- 1 grid+sliders, 3 sliders only
    start_point  TEXT    NOT NULL,
    target_point TEXT    NOT NULL,
    target_stimulus INTEGER,                                 -- stimulus index when the target is one
    started_at   INTEGER,                                    -- first served
    finished_at  INTEGER,
    final_point  TEXT,
    client_ms    REAL,                                       -- client clock at finish
    n_ops        INTEGER NOT NULL DEFAULT 0 CHECK (n_ops >= 0),
    rating       INTEGER CHECK (rating BETWEEN 1 AND 5),
    rated_at     INTEGER,
    CHECK ((finished_at IS NULL) = (final_point IS NULL)),
    CHECK (rating IS NULL OR finished_at IS NOT NULL),
    UNIQUE (session, idx),                                   -- serves: the current trial
    UNIQUE (session, public_id)                              -- serves: ops, finish and rating by trial id
);
-- serves: the exports (all trials in session, idx order) use the UNIQUE (session, idx) index.

-- Every operation of every trial, in order: grid click, slider move, undo, redo.
CREATE TABLE match_ops (
    trial      INTEGER NOT NULL REFERENCES match_trials(id),
    seq        INTEGER NOT NULL CHECK (seq >= 0),            -- 0, 1, 2... within the trial
    type       TEXT    NOT NULL CHECK (type IN ('grid', 'slider', 'undo', 'redo')),
    point      TEXT    NOT NULL,                             -- the current point after the operation
    axis       INTEGER,                                      -- grid row or slider axis
    col        INTEGER,                                      -- grid column
    step       REAL,                                         -- grid step size
    client_ms  REAL    NOT NULL,                             -- client clock (performance.now() + epoch)
    server_ms  INTEGER NOT NULL,                             -- when the server committed it
    PRIMARY KEY (trial, seq)                                 -- serves: idempotent repeats, exports in order
) WITHOUT ROWID;
