"""The usability study: studies, participants, counterbalanced run sheets, trials and
their telemetry and automatic scoring, questionnaires, statistics and CSV import and
export. Its rows live in the database of server/db."""
