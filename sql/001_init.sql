-- 001_init.sql: triad's first schema (one transaction, PRAGMA user_version 1).
-- Times are integer milliseconds since the Unix epoch (UTC).
-- Stimulus indices are positions in the config's stimulus list (the solver index).

-- The one experiment this database holds.
CREATE TABLE experiment (
    id          INTEGER PRIMARY KEY CHECK (id = 1),
    name        TEXT    NOT NULL,
    state       TEXT    NOT NULL DEFAULT 'running' CHECK (state IN ('running', 'converged')),
    seed        INTEGER NOT NULL,
    created_at  INTEGER NOT NULL,
    finished_at INTEGER
);

CREATE TABLE stimuli (
    idx   INTEGER PRIMARY KEY CHECK (idx >= 0),
    id    TEXT    NOT NULL UNIQUE,
    image TEXT    NOT NULL              -- URL path under static_dir
);

-- Batch lifecycle (paper §4; server/README.md, Batches): exactly one row per
-- batch, the last one is current.
CREATE TABLE batches (
    idx          INTEGER PRIMARY KEY CHECK (idx >= 1),
    state        TEXT    NOT NULL CHECK (state IN ('active', 'complete')),
    selector     TEXT    NOT NULL,      -- name of the selector that chose it
    created_at   INTEGER NOT NULL,
    completed_at INTEGER,
    metrics      TEXT,                  -- selector's metrics JSON, or NULL
    CHECK ((state = 'complete') = (completed_at IS NOT NULL))
);

-- The unordered triplets {a < b < c} of each batch and their response counters.
CREATE TABLE batch_triplets (
    id          INTEGER PRIMARY KEY,
    batch       INTEGER NOT NULL REFERENCES batches(idx),
    a           INTEGER NOT NULL,
    b           INTEGER NOT NULL,
    c           INTEGER NOT NULL,
    score       REAL,                   -- selector's score (e.g. info gain), or NULL
    shuffle_key INTEGER NOT NULL,       -- random tie-break among equally loaded triplets
    n_pending   INTEGER NOT NULL DEFAULT 0 CHECK (n_pending >= 0),  -- test trials of unfinished sessions
    n_accepted  INTEGER NOT NULL DEFAULT 0 CHECK (n_accepted >= 0), -- test trials of accepted sessions
    CHECK (0 <= a AND a < b AND b < c),
    UNIQUE (batch, a, b, c)             -- also serves "triplets of batch ?" scans
);

CREATE TABLE sessions (
    id             INTEGER PRIMARY KEY,
    token          TEXT    NOT NULL UNIQUE,   -- 192 random bits, the participant's credential
    worker_id      TEXT    NOT NULL,
    assignment_id  TEXT,
    hit_id         TEXT,
    turk_submit_to TEXT,
    user_agent     TEXT,
    state          TEXT    NOT NULL CHECK (state IN ('training', 'experiment', 'done')),
    outcome        TEXT    CHECK (outcome IN ('accepted', 'rejected_training',
                                              'rejected_validation', 'abandoned')),
    current_idx    INTEGER NOT NULL DEFAULT 0, -- index of the first unanswered trial
    n_trials       INTEGER NOT NULL,
    n_training     INTEGER NOT NULL,
    training_errors INTEGER NOT NULL DEFAULT 0,
    validation_consistency REAL,
    completion_code TEXT   NOT NULL,
    salt           INTEGER NOT NULL,          -- per-session tie-break of the assignment order
    created_at     INTEGER NOT NULL,
    last_active_at INTEGER NOT NULL,
    finished_at    INTEGER,
    CHECK ((state = 'done') = (outcome IS NOT NULL))
);
-- serves: the repeat-worker check in session start
CREATE INDEX sessions_worker ON sessions(worker_id);
-- serves: the abandoned-session sweep (state <> 'done' AND last_active_at < ?)
CREATE INDEX sessions_activity ON sessions(state, last_active_at);

-- Every trial of every session, created when it is first served, filled in when answered.
CREATE TABLE trials (
    id            INTEGER PRIMARY KEY,
    session       INTEGER NOT NULL REFERENCES sessions(id),
    idx           INTEGER NOT NULL CHECK (idx >= 0),
    public_id     TEXT    NOT NULL,           -- trial id in the API
    kind          TEXT    NOT NULL CHECK (kind IN ('training', 'test', 'validation')),
    training_item INTEGER,                    -- training: index into the config's training list
    triplet       INTEGER REFERENCES batch_triplets(id), -- test and validation
    repeat_of     INTEGER REFERENCES trials(id),         -- validation: the original test trial
    ta INTEGER, tb INTEGER, tc INTEGER,       -- canonical triplet (test, validation)
    s0 INTEGER, s1 INTEGER, s2 INTEGER,       -- stimulus shown at positions 0, 1, 2
    correct_a INTEGER, correct_b INTEGER,     -- training: the correct positions
    served_at     INTEGER,
    answered_at   INTEGER,
    pos_a INTEGER, pos_b INTEGER,             -- chosen positions, pos_a < pos_b
    rt_ms         INTEGER,                    -- client response time
    correct       INTEGER,                    -- training: right; validation: consistent
    rejected      INTEGER NOT NULL DEFAULT 0 CHECK (rejected IN (0, 1)),
    reply         TEXT,                       -- the JSON reply to the answer, for idempotent repeats
    CHECK ((answered_at IS NULL) OR (served_at IS NOT NULL AND pos_a < pos_b)),
    UNIQUE (session, idx),                    -- serves: current trial of a session
    UNIQUE (session, public_id)               -- serves: answer lookup by trial id
);
-- serves: "never the same triplet twice to one participant"
CREATE INDEX trials_seen ON trials(session, ta, tb, tc);
-- serves: exports and counts by kind
CREATE INDEX trials_answered ON trials(kind, answered_at);
