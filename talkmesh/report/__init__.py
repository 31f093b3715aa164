"""Measures against the demo truth and the speech-video measures, the report's figures, and the preview
video."""
