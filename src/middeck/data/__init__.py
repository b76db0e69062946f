"""Numbers from the sources, as data: the thesis's tables and the DICE geometry.

The bottom layer with :mod:`middeck.bundles`: it imports nothing of middeck's, so that the
scenario schema (its defaults) and the physics core (its reference cases) read the same numbers.
"""
