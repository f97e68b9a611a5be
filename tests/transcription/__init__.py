"""Tests of the transcription layer."""
