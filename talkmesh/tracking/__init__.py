"""48-point tracking: the points as data and their checks, first points from a landmark detector, template
windows, the tracker, and whole clips (drive videos, the corpus, synthesized faces)."""
