"""Training configurations for ``lerobot-train --config_path=...`` (shipped in the wheel)."""
