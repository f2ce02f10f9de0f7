-- 005_field.sql: real participants only (server/README.md). The platform's own records
-- of who submitted (an MTurk batch-results CSV, a Prolific submissions export),
-- imported by `triad reconcile`, and each session's reconciliation against them.

-- One row per assignment/submission as the platform lists it; a re-import of
-- the same platform record updates its status.
CREATE TABLE platform_records (
    id              INTEGER PRIMARY KEY,
    platform        TEXT    NOT NULL CHECK (platform IN ('mturk', 'prolific')),
    source          TEXT    NOT NULL,            -- the file name imported
    line            INTEGER NOT NULL,            -- record's line in it
    worker_id       TEXT    NOT NULL,            -- MTurk WorkerId / Prolific Participant id
    assignment_id   TEXT    NOT NULL DEFAULT '', -- MTurk AssignmentId / Prolific Submission id
    status          TEXT    NOT NULL,            -- as the platform gives it, e.g. Approved, AWAITING REVIEW
    completion_code TEXT,                        -- what the worker entered, when the file has it
    imported_at     INTEGER NOT NULL,
    UNIQUE (platform, worker_id, assignment_id)  -- a re-import updates, never duplicates
);
-- serves: matching a session to its record (by worker and assignment, or worker alone)
CREATE INDEX platform_records_worker ON platform_records(worker_id, assignment_id);

-- The reconciliation of each session with the records: confirmed (the
-- platform has it as submitted, same worker and assignment) or unmatched.
CREATE TABLE reconciliation (
    session       INTEGER PRIMARY KEY REFERENCES sessions(id),
    state         TEXT    NOT NULL CHECK (state IN ('confirmed', 'unmatched')),
    record        INTEGER REFERENCES platform_records(id),
    reason        TEXT    NOT NULL,              -- why, in words
    reconciled_at INTEGER NOT NULL,
    CHECK ((state = 'confirmed') = (record IS NOT NULL))
);

-- The server's own response time beside the client's rt_ms: from the trial's
-- first serve to the answer's arrival (both server clocks), never written.
ALTER TABLE trials ADD COLUMN server_rt_ms INTEGER
    GENERATED ALWAYS AS (answered_at - served_at) VIRTUAL;
