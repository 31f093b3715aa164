"""The embedded demo studio: a procedural face rig, speech, articulation, a renderer and the ground truth.

Everything is made from code, deterministically from a seed, so the workflow runs with no data of one's
own and every stage can be measured. Only the metric rules may read what the studio calls truth.
"""
