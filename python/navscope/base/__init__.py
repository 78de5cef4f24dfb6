"""What every stage shares and nothing else: errors aside, atomic output, the safe JSON and YAML forms, untrusted names and paths, the number rule, solution names and the progress signature."""
