"""The 22-joint skeleton, name maps (SMPL-X, SMPL, Mixamo, CMU), units, and BVH <-> BodyMotion."""

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoigen.data import skeleton as sk
from hoigen.errors import HoigenError
from hoigen.geometry.kinematics import forward_kinematics, local_from_world_rotations
from hoigen.io.bvh import Bvh, read_bvh, write_bvh

SPEC_ORDER = (
    "pelvis left_hip left_knee left_ankle left_foot right_hip right_knee right_ankle right_foot spine1 "
    "spine2 spine3 left_collar left_shoulder left_elbow left_wrist neck head right_collar right_shoulder "
    "right_elbow right_wrist"
).split()
UPPER = "LeftShoulder LeftArm LeftForeArm LeftHand Neck Head RightShoulder RightArm RightForeArm RightHand"


def test_body_joints_and_tree():
    assert list(sk.BODY_JOINTS) == SPEC_ORDER and sk.NUM_BODY_JOINTS == 22
    par = {sk.BODY_JOINTS[j]: (sk.BODY_JOINTS[p] if p >= 0 else None) for j, p in enumerate(sk.BODY_PARENTS)}
    assert par["pelvis"] is None
    assert par["left_hip"] == par["right_hip"] == par["spine1"] == "pelvis"
    assert par["left_collar"] == par["right_collar"] == par["neck"] == "spine3"
    assert par["head"] == "neck" and par["left_wrist"] == "left_elbow" and par["right_foot"] == "right_ankle"
    assert all(p < j for j, p in enumerate(sk.BODY_PARENTS))
    with pytest.raises(ValueError):
        sk.BODY_PARENTS[1] = 5


def test_index_constants():
    for const in (
        "PELVIS",
        "LEFT_FOOT",
        "RIGHT_FOOT",
        "LEFT_HIP",
        "RIGHT_HIP",
        "LEFT_SHOULDER",
        "RIGHT_SHOULDER",
    ):
        assert sk.BODY_JOINTS[getattr(sk, const)] == const.lower()
    for const in ("LEFT_ANKLE", "RIGHT_ANKLE", "LEFT_WRIST", "RIGHT_WRIST"):
        assert sk.BODY_JOINTS[getattr(sk, const)] == const.lower()
    assert (sk.PELVIS, sk.LEFT_FOOT, sk.RIGHT_FOOT, sk.LEFT_SHOULDER, sk.RIGHT_SHOULDER) == (0, 4, 8, 13, 19)
    assert sk.CONTACT_JOINTS == (0, 21, 15, 7, 3)


def test_normalize_joint_name():
    assert sk.normalize_joint_name("mixamorig:LeftUpLeg") == "leftupleg"
    assert sk.normalize_joint_name("MIXAMORIG1:Hips") == sk.normalize_joint_name("mixamorig_hips") == "hips"
    assert sk.normalize_joint_name("L_Hip") == "lhip" and sk.normalize_joint_name("left_hip") == "lefthip"


# --------------------------------------------------------------------------- synthetic skeletons


def _chain(spec):
    """[(name, parent name or None, offset)] -> names, parents, offsets."""
    names = [n for n, _, _ in spec]
    parents = [-1 if p is None else names.index(p) for _, p, _ in spec]
    return names, parents, np.array([o for _, _, o in spec], dtype=np.float64)


def _mixamo_spec(prefix="mixamorig:", unit=100.0):
    s = []

    def add(name, parent, off):
        s.append((prefix + name, None if parent is None else prefix + parent, np.array(off) * unit))

    add("Hips", None, [0, 0, 0])
    add("Spine", "Hips", [0, 0.1, 0])
    add("Spine1", "Spine", [0, 0.12, 0])
    add("Spine2", "Spine1", [0, 0.14, 0])
    add("Neck", "Spine2", [0, 0.16, 0])
    add("Head", "Neck", [0, 0.1, 0.02])
    add("HeadTop_End", "Head", [0, 0.18, 0])
    for side, sx in (("Left", 1), ("Right", -1)):
        add(f"{side}Shoulder", "Spine2", [sx * 0.06, 0.12, 0])
        add(f"{side}Arm", f"{side}Shoulder", [sx * 0.12, 0, 0])
        add(f"{side}ForeArm", f"{side}Arm", [sx * 0.27, 0, 0])
        add(f"{side}Hand", f"{side}ForeArm", [sx * 0.26, 0, 0])
        add(f"{side}HandIndex1", f"{side}Hand", [sx * 0.1, 0, 0])
        add(f"{side}UpLeg", "Hips", [sx * 0.09, -0.05, 0])
        add(f"{side}Leg", f"{side}UpLeg", [0, -0.42, 0])
        add(f"{side}Foot", f"{side}Leg", [0, -0.41, 0])
        add(f"{side}ToeBase", f"{side}Foot", [0, -0.05, 0.13])
    return s


def _cmu_spec():
    s = [("Hips", None, [0, 0, 0])]
    for side, sx, s1 in (("Left", 1, "L"), ("Right", -1, "R")):
        s += [
            (f"{s1}HipJoint", "Hips", [0, 0, 0]),
            (f"{side}UpLeg", f"{s1}HipJoint", [sx * 0.09, -0.08, 0.03]),
        ]
        s += [
            (f"{side}Leg", f"{side}UpLeg", [sx * 0.1, -0.4, 0]),
            (f"{side}Foot", f"{side}Leg", [0, -0.4, 0]),
        ]
        s += [(f"{side}ToeBase", f"{side}Foot", [0, -0.03, 0.12])]
    s += [
        ("LowerBack", "Hips", [0, 0.05, 0]),
        ("Spine", "LowerBack", [0, 0.12, 0]),
        ("Spine1", "Spine", [0, 0.12, 0]),
    ]
    s += [("Neck", "Spine1", [0, 0.1, 0]), ("Neck1", "Neck", [0, 0.08, 0]), ("Head", "Neck1", [0, 0.08, 0])]
    for side, sx, s1 in (("Left", 1, "L"), ("Right", -1, "R")):
        s += [
            (f"{side}Shoulder", "Spine1", [sx * 0.02, 0.1, 0]),
            (f"{side}Arm", f"{side}Shoulder", [sx * 0.17, 0, 0]),
        ]
        s += [
            (f"{side}ForeArm", f"{side}Arm", [sx * 0.28, 0, 0]),
            (f"{side}Hand", f"{side}ForeArm", [sx * 0.25, 0, 0]),
        ]
        s += [
            (f"{side}FingerBase", f"{side}Hand", [sx * 0.04, 0, 0]),
            (f"{s1}Thumb", f"{side}Hand", [sx * 0.03, 0, 0]),
        ]
    return s


def _random_bvh(spec, T=5, order="ZYX", root_height=1.0, seed=0):
    """Random motion on a skeleton; frame 0 is the rest pose (all angles 0)."""
    names, parents, offsets = _chain(spec)
    J = len(names)
    rng = np.random.default_rng(seed)
    local = Rotation.from_rotvec(rng.normal(scale=0.4, size=(T * J, 3))).as_matrix().reshape(T, J, 3, 3)
    local[0] = np.eye(3)
    root = np.stack([rng.normal(size=T), np.full(T, root_height), rng.normal(size=T)], -1)
    root[0] = [0, root_height, 0]
    return Bvh.from_rotations(names, parents, offsets, local, root, 30, order)


def _source_fk(bvh):
    return forward_kinematics(bvh.parents, bvh.local_translations(), bvh.local_rotations())


def _check_mapped(motion, bvh, expected_names, scale):
    pos, rot = _source_fk(bvh)
    idx = [bvh.names.index(n) for n in expected_names]
    assert motion.source_names == list(expected_names) and motion.scale == scale
    np.testing.assert_allclose(motion.positions, pos[:, idx] * scale, atol=1e-12)
    np.testing.assert_allclose(motion.rotations, rot[:, idx], atol=1e-12)


@pytest.mark.parametrize("prefix", ["mixamorig:", "", "MixamoRig1:"])
def test_mixamo_in_centimetres_maps_and_scales(tmp_path, prefix):
    bvh = _random_bvh(_mixamo_spec(prefix), root_height=100.0)
    path = write_bvh(tmp_path / "mixamo.bvh", bvh, precision=6)
    motion = sk.load_body_motion(path)
    expect = "Hips LeftUpLeg LeftLeg LeftFoot LeftToeBase RightUpLeg RightLeg RightFoot RightToeBase "
    expect += "Spine Spine1 Spine2 " + UPPER
    _check_mapped(motion, read_bvh(path), [prefix + n for n in expect.split()], 0.01)
    rest = motion.positions[0]  # frame 0 is the rest pose: metres now
    assert 1.4 < rest[sk.HEAD, 1] - rest[sk.LEFT_FOOT, 1] < 1.8
    np.testing.assert_allclose(motion.offsets[sk.LEFT_KNEE], [0, -0.42, 0], atol=1e-6)


def test_cmu_names_with_bridge_joints(tmp_path):
    bvh = _random_bvh(_cmu_spec())
    motion = sk.body_motion_from_bvh(bvh)
    expect = "Hips LeftUpLeg LeftLeg LeftFoot LeftToeBase RightUpLeg RightLeg RightFoot RightToeBase "
    expect += "LowerBack Spine Spine1 " + UPPER
    _check_mapped(motion, bvh, expect.split(), 1.0)
    # offsets at the rest pose: sums of the source offsets over the skipped bridge joints
    off = dict(zip(bvh.names, bvh.offsets, strict=True))
    np.testing.assert_allclose(motion.offsets[sk.LEFT_HIP], off["LHipJoint"] + off["LeftUpLeg"], atol=1e-12)
    np.testing.assert_allclose(motion.offsets[sk.HEAD], off["Neck1"] + off["Head"], atol=1e-12)
    np.testing.assert_allclose(motion.offsets[sk.PELVIS], 0)
    scaled = sk.body_motion_from_bvh(bvh, scale=0.5)  # explicit scale wins over the detection
    np.testing.assert_allclose(scaled.positions, 0.5 * motion.positions)


def test_smpl_style_names_in_smpl_order():
    smpl = "Pelvis L_Hip R_Hip Spine1 L_Knee R_Knee Spine2 L_Ankle R_Ankle Spine3 L_Foot R_Foot Neck".split()
    smpl += (
        "L_Collar R_Collar Head L_Shoulder R_Shoulder L_Elbow R_Elbow L_Wrist R_Wrist L_Hand R_Hand".split()
    )
    parents = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
    offsets = np.random.default_rng(1).normal(scale=0.1, size=(24, 3))
    spec = [(n, None if p < 0 else smpl[p], o) for n, p, o in zip(smpl, parents, offsets, strict=True)]
    bvh = _random_bvh(spec)
    index, conv = sk.match_body_joints(bvh.names, bvh.parents)
    assert conv == "smplx"
    assert [bvh.names[i] for i in index][:5] == ["Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Foot"]
    motion = sk.body_motion_from_bvh(bvh)
    _check_mapped(motion, bvh, [bvh.names[i] for i in index], 1.0)


def test_unmappable_skeleton_lists_missing_joints(tmp_path):
    spec = [
        ("root", None, [0, 0, 0]),
        ("thigh_l", "root", [0.1, -0.1, 0]),
        ("calf_l", "thigh_l", [0, -0.4, 0]),
    ]
    path = write_bvh(tmp_path / "unreal.bvh", _random_bvh(spec))
    with pytest.raises(HoigenError, match=r"unreal\.bvh.*cannot map 22 of the 22 body joints") as err:
        sk.load_body_motion(path)
    assert "left_hip" in str(err.value) and "right_wrist" in str(err.value) and "\n" not in str(err.value)
    # one joint short of Mixamo: exactly that one is listed
    spec = [s for s in _mixamo_spec() if not s[0].endswith(("LeftHand", "LeftHandIndex1"))]
    path = write_bvh(tmp_path / "handless.bvh", _random_bvh(spec, root_height=100))
    msg = "cannot map 1 of the 22 body joints (closest name convention 'mixamo'): left_wrist"
    with pytest.raises(HoigenError, match=re.escape(msg)):
        sk.load_body_motion(path)


def test_mapping_that_breaks_the_tree_is_rejected():
    # the arm hangs off the hips instead of the collar (still parents-before-children)
    spec = [(n, "mixamorig:Hips" if n.endswith(":LeftArm") else p, o) for n, p, o in _mixamo_spec()]
    with pytest.raises(HoigenError, match="is not below"):
        sk.body_motion_from_bvh(_random_bvh(spec), path="x.bvh")


def test_generated_motion_round_trip(tmp_path):
    # random world rotations and root path on a SAMP-like 22-joint skeleton
    T = 40
    rng = np.random.default_rng(2)
    offsets = rng.normal(scale=0.15, size=(22, 3))
    offsets[0] = 0
    world = Rotation.from_rotvec(rng.normal(scale=1.5, size=(T * 22, 3))).as_matrix().reshape(T, 22, 3, 3)
    root = np.cumsum(rng.normal(scale=0.02, size=(T, 3)), axis=0) + [0, 0.9, 0]
    bvh = sk.body_motion_to_bvh(root, world, offsets, fps=30)
    assert bvh.names == SPEC_ORDER and bvh.channels[0][:3] == ["Xposition", "Yposition", "Zposition"]
    leaves = {n for n, e in zip(bvh.names, bvh.end_sites, strict=True) if e is not None}
    assert leaves == {"head", "left_foot", "right_foot", "left_wrist", "right_wrist"}
    motion = sk.load_body_motion(write_bvh(tmp_path / "gen.bvh", bvh))
    assert motion.fps == 30.0 and motion.scale == 1.0 and motion.source_names == SPEC_ORDER
    np.testing.assert_allclose(motion.rotations, world, atol=1e-5)
    np.testing.assert_allclose(motion.positions[:, 0], root, atol=0.5e-4)
    # joint positions: FK of the 22-joint skeleton with the given offsets
    local_t = np.broadcast_to(offsets, (T, 22, 3)).copy()
    local_t[:, 0] = root
    expect, _ = forward_kinematics(
        sk.BODY_PARENTS, local_t, local_from_world_rotations(sk.BODY_PARENTS, world)
    )
    np.testing.assert_allclose(motion.positions, expect, atol=1e-4)
    np.testing.assert_allclose(motion.offsets, offsets, atol=1e-5)


# -------------------------------------------------------------------------------------- real data


def test_real_clip(samp_dir):
    clip = samp_dir / "sofa"
    if not clip.exists():
        clip = sorted(p.parent for p in samp_dir.glob("*/motion.bvh"))[0]
    bvh = read_bvh(clip / "motion.bvh")
    motion = sk.load_body_motion(clip / "motion.bvh")
    assert motion.positions.shape == (bvh.num_frames, 22, 3) and motion.rotations.shape == (
        bvh.num_frames,
        22,
        3,
        3,
    )
    assert motion.source_names == SPEC_ORDER and motion.fps == 30.0 and motion.scale == 1.0
    np.testing.assert_allclose(motion.positions[:, sk.PELVIS], bvh.motion[:, :3], atol=1e-12)  # root channels
    # the 22-joint offsets are SMPL-X's: SAMP keeps every intermediate joint
    np.testing.assert_allclose(
        motion.offsets[1:], bvh.offsets[[bvh.names.index(n) for n in SPEC_ORDER[1:]]], atol=1e-9
    )
    # standing ('Idle', pelvis above 0.75 m): head about 1.6 m above the floor, feet near it
    labels = np.array(json.loads((clip / "meta.json").read_text())["labels"]["per_frame"])
    standing = (labels == 0) & (motion.positions[:, sk.PELVIS, 1] > 0.75)
    assert standing.sum() > 30
    assert 1.55 < np.median(motion.positions[standing, sk.HEAD, 1]) < 1.65
    assert abs(np.median(motion.positions[standing][:, [sk.LEFT_FOOT, sk.RIGHT_FOOT], 1].min(1))) < 0.05
    # the 22-joint BVH of this motion reproduces its joint positions
    b22 = motion.to_bvh()
    pos, _ = forward_kinematics(b22.parents, b22.local_translations(), b22.local_rotations())
    np.testing.assert_allclose(pos, motion.positions, atol=1e-9)
