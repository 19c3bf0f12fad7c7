"""Settings: parameter declarations with unit and range (schema), TOML config loading with
errors that name file, key and range, and the MAVLink parameter table."""
