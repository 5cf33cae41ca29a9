"""Persistence: the engine and its migrations, the schema, experimenter accounts and
paired devices. Below training and study, which keep their data here."""
