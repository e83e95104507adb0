"""hoigen: hierarchical generation of human-object interactions (HGHOI) in pure Python.

The sub-packages in layers; a package imports only from the layers below it (no import runs back
up, no circles; ``tests/test_layers.py`` checks it):

1. ``errors``                  the one user-facing error type
2. ``geometry``, ``diffusion`` rotations, roots, object and scene fields, sensors, the goal
                               finder; the noise scheduler, the sampling loop, ``SamplingOptions``
3. ``io``                      file formats: BVH, meshes, scene files, atomic writes
4. ``data``                    clips, skeleton mapping, features, windows, statistics, the cache
5. ``models``, ``export``      the stage registry, the networks with their condition builders,
                               checkpoints and the chain's weights; the npz / BVH / GLB / SMPL-X
                               files of a motion
6. ``train``, ``viz``          stage batches, the loop, presets; pictures, the viewer, renders
7. ``pipeline``                in three floors: ``pipeline.body`` the body fixes (skeleton fit,
                               push out, planted feet); ``pipeline.engine`` the chain of stages,
                               its methods, goals, a room and its paths; ``pipeline`` itself the
                               front door: the request, generation, jobs, outputs
8. ``eval``, ``serve``         the benchmark protocol and its metrics, the speed bench; the web page
                               and HTTP API around warm weights
9. ``cli``                     the command line
"""

__version__ = "0.1.0"
