-- tests/store/v1.sql: the master's state-file schema at version 1 (commit 97435ae, migration 0 of
-- master/store.c), byte for byte, one statement a line: the SQL text SQLite keeps in sqlite_schema
-- must match what the migrations make. Frozen: never edit it, as shipped migrations never change.
CREATE TABLE meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
INSERT INTO meta (key, value) VALUES ('next_job_id', 1);
CREATE TABLE jobs (  id INTEGER PRIMARY KEY,  priority INTEGER NOT NULL,  scene TEXT NOT NULL,  first_frame INTEGER NOT NULL,  last_frame INTEGER NOT NULL CHECK (last_frame >= first_frame),  output TEXT NOT NULL,  state TEXT NOT NULL CHECK (state IN ('queued','running','done','failed','cancelled')),  message TEXT NOT NULL DEFAULT '',  submitted REAL NOT NULL,  started REAL,  ended REAL);
CREATE TABLE frames (  job INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,  frame INTEGER NOT NULL,  written REAL NOT NULL,  PRIMARY KEY (job, frame)) WITHOUT ROWID;
CREATE TABLE events (  seq INTEGER PRIMARY KEY AUTOINCREMENT,  job INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,  t REAL NOT NULL,  kind TEXT NOT NULL,  text TEXT NOT NULL);
CREATE INDEX events_by_job ON events (job, seq);
