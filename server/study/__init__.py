"""Persistence and, later, the usability study: SQLAlchemy models, the database,
migrations; statistics, questionnaires and exports come with the study issue."""
