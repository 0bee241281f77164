"""Configuration: reading the project's TOML files (parameters, scenarios, rigs, ICDs, campaigns)."""
