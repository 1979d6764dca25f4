#!/usr/bin/env python3
"""Builds fixture.txt, the scene the NiTE2 double (nite_double.c) plays, from a real
Kinect v2 recording: microsoft/LabanotationSuite KinectReader/Data/joints.csv
(../shared/data/kinect-v2-labanotation/Rec01_joints.csv, MIT licence, see LICENSE.Rec01).

    python3 tests/nite_double/make_fixture.py ../shared/data/kinect-v2-labanotation/Rec01_joints.csv \
        > tests/nite_double/fixture.txt

Scene (90 frames, the recording's own timestamps):
  user 1: the performer, frames 0..74 (then leaves: NiTE reports LOST);
  user 2: the same performer 30 frames later, 0.9 m to the sensor's left, frames 15..59;
  frames 75..89: nobody.
Each user line holds the 15 NiTE joints in NiteJointType order, each as
x y z (millimetres) positionConfidence qx qy qz qw orientationConfidence.
Kinect v2 camera space and NiTE's real-world space share axes (Y up, Z away from the
sensor); Kinect tracking states 2/1/0 become confidences 1/0.5/0. The torso carries the
heading (yaw from the hip line) as its orientation, confidence 1; the other joints have
no orientation (confidence 0), as NiTE reports joints it cannot orient.
"""
import math
import sys

KINECT = ["SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft",
          "HandLeft", "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft",
          "KneeLeft", "AnkleLeft", "FootLeft", "HipRight", "KneeRight", "AnkleRight",
          "FootRight", "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight"]
# NiteJointType order -> the Kinect joint at the same place (moodcast's NiteJoint::kinect).
NITE = ["Head", "Neck", "ShoulderLeft", "ShoulderRight", "ElbowLeft", "ElbowRight", "HandLeft",
        "HandRight", "SpineMid", "HipLeft", "HipRight", "KneeLeft", "KneeRight", "AnkleLeft",
        "AnkleRight"]
CONFIDENCE = {2: 1.0, 1: 0.5, 0: 0.0}


def read(path):
    frames = []
    for line in open(path):
        cells = [c for c in line.strip().split(",") if c != ""]
        if len(cells) < 1 + 25 * 4:
            continue
        ticks = int(cells[0])
        joints = {}
        for i, name in enumerate(KINECT):
            x, y, z, s = cells[1 + 4 * i: 5 + 4 * i]
            joints[name] = (float(x), float(y), float(z), int(float(s)))
        frames.append((ticks, joints))
    return frames


def user_line(uid, joints, dx_m):
    out = [f"user {uid}"]
    hl, hr = joints["HipLeft"], joints["HipRight"]
    yaw = math.atan2(-(hr[2] - hl[2]), hr[0] - hl[0])
    for name in NITE:
        x, y, z, s = joints[name]
        q = (0.0, 0.0, 0.0, 1.0, 0.0)
        if name == "SpineMid":
            q = (0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2), 1.0)
        out.append(f"{(x + dx_m) * 1000:.3f} {y * 1000:.3f} {z * 1000:.3f} {CONFIDENCE[s]:g} "
                   f"{q[0]:.6f} {q[1]:.6f} {q[2]:.6f} {q[3]:.6f} {q[4]:g}")
    return " ".join(out)


def main():
    frames = read(sys.argv[1])
    t0 = frames[0][0]
    print("# NiTE2 double scene from Rec01_joints.csv (microsoft/LabanotationSuite, MIT); see make_fixture.py")
    for k in range(90):
        ticks, joints = frames[k]
        print(f"frame {(ticks - t0) // 10}")
        if k < 75:
            print(user_line(1, joints, 0.0))
        if 15 <= k < 60:
            print(user_line(2, frames[k + 30][1], 0.9))


main()
