"""What every stage shares: the user-error type, progress logging, the workflow settings, the 48 feature points,
and shared geometry."""
