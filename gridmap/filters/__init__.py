"""The filter framework: filter base class, parameters, chains from YAML, plugin discovery."""
