-- 003_imports.sql: triplets imported from other tools by `triad import`.
-- They are classic judgements, "head is closer to near than to far", so they
-- live apart from this server's own odd-one-out trials; GET
-- /api/v1/admin/export/imported.csv gives them back as head,near,far CSV.
-- (If the adaptive selector's 002_adaptive.sql lands first, renumber this file 003.)
CREATE TABLE imported_triplets (
    id          INTEGER PRIMARY KEY,
    source      TEXT    NOT NULL,             -- --source, default the file name
    format      TEXT    NOT NULL CHECK (format IN ('classic', 'salmon')),
    line        INTEGER NOT NULL,             -- record's line in the source file
    head        INTEGER NOT NULL REFERENCES stimuli(idx),
    near        INTEGER NOT NULL REFERENCES stimuli(idx),
    far         INTEGER NOT NULL REFERENCES stimuli(idx),
    worker_id   TEXT,
    imported_at INTEGER NOT NULL,             -- ms since the epoch
    CHECK (head <> near AND head <> far AND near <> far),
    UNIQUE (source, line)                     -- importing a file again adds nothing;
                                              -- serves: the export's source order
);
