-- tests/store/v2.sql: what schema version 2 (commit 6435cdd, migration 1 of master/store.c)
-- added to version 1 (tests/store/v1.sql), byte for byte, one statement a line: the SQL text
-- SQLite keeps in sqlite_schema must match what the migrations make. Frozen: never edit it.
CREATE TABLE pending_frames (  job INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,  frame INTEGER NOT NULL,  path TEXT NOT NULL,  prev_ino INTEGER NOT NULL,  prev_mtime_ns INTEGER NOT NULL,  PRIMARY KEY (job, frame)) WITHOUT ROWID;;
