-- 004_batch_fallback.sql: a batch its selector could not choose (server/README.md, Batches).
-- When the adaptive step fails the scheduler still commits a batch, drawn at
-- random; `selector` then says 'random' and `fallback` why ("adaptive: the
-- fitted K is zero ..."), so the dashboard and the API can show it as such.
-- NULL: the batch is its selector's own choice.
ALTER TABLE batches ADD COLUMN fallback TEXT;
