"""hoigen: hierarchical generation of human-object interactions (HGHOI) in pure Python.

Data flows top to bottom through the sub-packages: geometry -> io -> data -> models ->
diffusion -> train -> pipeline -> eval -> viz.
"""

__version__ = "0.1.0"
