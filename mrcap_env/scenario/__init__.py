"""What an episode is made of: scenario config, presets, formations, layouts, scenario files."""
