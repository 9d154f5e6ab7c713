"""Robot descriptions shipped with lerobot-skelwam: one YAML file per embodiment."""
