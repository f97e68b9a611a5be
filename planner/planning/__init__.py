"""Planning layer: problem specifications, simulator, transcription, solve and verification."""
