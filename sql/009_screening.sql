-- 009_screening.sql: the fair screening rule (server/README.md "Screening").
-- What decided a finished session, as JSON: the rule, the deciding test, its
-- statistic and threshold, and both tests' figures (store_screen.c).
ALTER TABLE sessions ADD COLUMN screening TEXT;
-- A validation trial's predicted repeat consistency (Σ p_k² under the newest
-- fit when it was served); NULL without a fit.
ALTER TABLE trials ADD COLUMN expect REAL;
-- serves: the other sessions' answers to a triplet (the crowd reference) and
-- a session's repeats (choosing a validation trial's original)
CREATE INDEX trials_triplet ON trials(triplet);
CREATE INDEX trials_repeat ON trials(session, repeat_of);
