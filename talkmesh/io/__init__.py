"""File formats: one module per format. Every writer writes to a temporary name and renames,
so a killed job never leaves a file that looks finished."""
