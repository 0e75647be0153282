"""Configuration: the parameter schema, scenario files and the typed run configuration."""
