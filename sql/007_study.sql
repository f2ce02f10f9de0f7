-- 007_study.sql: a researcher's own study (config/README.md).
-- sessions.platform: where the participant came from, as the page saw it
-- (mturk, prolific, kiosk, none); NULL for sessions started before this
-- migration. It picks Prolific's fixed per-outcome codes and keeps Prolific
-- rows out of the MTurk assignments file.
ALTER TABLE sessions ADD COLUMN platform TEXT
    CHECK (platform IS NULL OR platform IN ('mturk', 'prolific', 'kiosk', 'none'));

-- The answers of the optional end-of-study questions step (study.questions),
-- one JSON object {question id: answer} per session, saved once it is done.
CREATE TABLE session_questions (
    session    INTEGER PRIMARY KEY REFERENCES sessions(id),
    answers    TEXT    NOT NULL CHECK (json_valid(answers)),
    created_at INTEGER NOT NULL
);
