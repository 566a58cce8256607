"""Pure numerical control cores (numpy in, numpy out)."""
