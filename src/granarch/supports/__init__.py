"""Support layer (above granarch.jit): the compiled support rules and the chord test."""
