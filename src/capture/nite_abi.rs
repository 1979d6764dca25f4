//! `#[repr(C)]` declarations of the NiTE 2.2 C API (`NiteCTypes.h`, `NiteCEnums.h`,
//! `NiteCAPI.h`), the part moodcast calls: the user tracker, skeleton tracking and
//! smoothing, frames, users, joints with position and orientation confidence.
//!
//! NiTE2 is proprietary and loaded at run time ([`super::nite`]), so there are no
//! headers to run bindgen on; the sizes and offsets below are the x86-64 (LP64) layout of
//! those headers and are asserted at compile time. The NiTE2 test double
//! (`tests/nite_double/nite_double.c`) declares the same structs from the header text and
//! asserts the same numbers with `_Static_assert`, so the two sides are checked against
//! each other by two compilers.

use std::ffi::{c_float, c_int, c_ulonglong, c_void};

/// `NiteUserId` (`short int`).
pub type NiteUserId = i16;

/// `NiteStatus`.
pub type NiteStatus = c_int;
pub const NITE_STATUS_OK: NiteStatus = 0;
pub const NITE_STATUS_ERROR: NiteStatus = 1;
pub const NITE_STATUS_BAD_USER_ID: NiteStatus = 2;
pub const NITE_STATUS_OUT_OF_FLOW: NiteStatus = 3;

/// `NiteJointType` (0 = head ... 14 = right foot, the order of [`crate::skeleton::NiteJoint`]).
pub type NiteJointType = c_int;
pub const NITE_JOINT_COUNT: usize = 15;
pub const NITE_POSE_COUNT: usize = 2;

/// `NiteSkeletonState`.
pub type NiteSkeletonState = c_int;
pub const NITE_SKELETON_NONE: NiteSkeletonState = 0;
pub const NITE_SKELETON_CALIBRATING: NiteSkeletonState = 1;
pub const NITE_SKELETON_TRACKED: NiteSkeletonState = 2;
pub const NITE_SKELETON_CALIBRATION_ERROR_NOT_IN_POSE: NiteSkeletonState = 3;
pub const NITE_SKELETON_CALIBRATION_ERROR_HANDS: NiteSkeletonState = 4;
pub const NITE_SKELETON_CALIBRATION_ERROR_HEAD: NiteSkeletonState = 5;
pub const NITE_SKELETON_CALIBRATION_ERROR_LEGS: NiteSkeletonState = 6;
pub const NITE_SKELETON_CALIBRATION_ERROR_TORSO: NiteSkeletonState = 7;

/// `NiteUserState` bit flags of `NiteUserData::state`.
pub const NITE_USER_STATE_VISIBLE: c_int = 1;
pub const NITE_USER_STATE_NEW: c_int = 2;
pub const NITE_USER_STATE_LOST: c_int = 4;

/// `NitePoseType`.
pub type NitePoseType = c_int;

/// `NitePoint3f`: millimetres in NiTE's real-world space.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NitePoint3f {
    pub x: c_float,
    pub y: c_float,
    pub z: c_float,
}

/// `NiteQuaternion`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NiteQuaternion {
    pub x: c_float,
    pub y: c_float,
    pub z: c_float,
    pub w: c_float,
}

/// `NiteSkeletonJoint`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NiteSkeletonJoint {
    pub joint_type: NiteJointType,
    pub position: NitePoint3f,
    /// 0..1 (NiTE gives 0, 0.5 or 1 in practice).
    pub position_confidence: c_float,
    pub orientation: NiteQuaternion,
    pub orientation_confidence: c_float,
}

/// `NiteBoundingBox`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NiteBoundingBox {
    pub min: NitePoint3f,
    pub max: NitePoint3f,
}

/// `NitePoseData`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NitePoseData {
    pub pose_type: NitePoseType,
    pub state: c_int,
}

/// `NiteSkeleton`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NiteSkeleton {
    pub joints: [NiteSkeletonJoint; NITE_JOINT_COUNT],
    pub state: NiteSkeletonState,
}

/// `NiteUserData`: one user in one frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NiteUserData {
    pub id: NiteUserId,
    pub bounding_box: NiteBoundingBox,
    pub center_of_mass: NitePoint3f,
    /// `NITE_USER_STATE_*` flags.
    pub state: c_int,
    pub skeleton: NiteSkeleton,
    pub poses: [NitePoseData; NITE_POSE_COUNT],
}

/// `NiteUserMap`: the per-pixel user labels (not read by moodcast).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct NiteUserMap {
    pub pixels: *mut NiteUserId,
    pub width: c_int,
    pub height: c_int,
    pub stride: c_int,
}

/// `NitePlane`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NitePlane {
    pub point: NitePoint3f,
    pub normal: NitePoint3f,
}

/// `NiteUserTrackerFrame`: what `niteReadUserTrackerFrame` hands out (reference counted;
/// give it back with `niteUserTrackerFrameRelease`).
#[repr(C)]
#[derive(Debug)]
pub struct NiteUserTrackerFrame {
    pub user_count: c_int,
    pub users: *mut NiteUserData,
    pub user_map: NiteUserMap,
    /// `OniFrame*` of the depth frame the users were found in (not read).
    pub depth_frame: *mut c_void,
    /// Microseconds, the depth frame's device clock.
    pub timestamp: c_ulonglong,
    pub frame_index: c_int,
    pub floor_confidence: c_float,
    pub floor: NitePlane,
}

/// `OniGeneralCallback`.
pub type OniGeneralCallback = Option<unsafe extern "C" fn(cookie: *mut c_void)>;

/// `NiteUserTrackerCallbacks`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct NiteUserTrackerCallbacks {
    pub ready_for_next_frame: OniGeneralCallback,
}

/// `NiteVersion`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NiteVersion {
    pub major: c_int,
    pub minor: c_int,
    pub maintenance: c_int,
    pub build: c_int,
}

/// `struct NiteUserTracker*` (opaque).
pub type NiteUserTrackerHandle = *mut c_void;

// The entry points, as function pointer types (resolved by name with libloading).
pub type NiteInitializeFn = unsafe extern "C" fn() -> NiteStatus;
pub type NiteShutdownFn = unsafe extern "C" fn();
pub type NiteGetVersionFn = unsafe extern "C" fn() -> NiteVersion;
pub type NiteInitializeUserTrackerFn =
    unsafe extern "C" fn(*mut NiteUserTrackerHandle) -> NiteStatus;
/// The first argument is an `openni::Device*`.
pub type NiteInitializeUserTrackerByDeviceFn =
    unsafe extern "C" fn(*mut c_void, *mut NiteUserTrackerHandle) -> NiteStatus;
pub type NiteShutdownUserTrackerFn = unsafe extern "C" fn(NiteUserTrackerHandle) -> NiteStatus;
pub type NiteStartSkeletonTrackingFn =
    unsafe extern "C" fn(NiteUserTrackerHandle, NiteUserId) -> NiteStatus;
pub type NiteStopSkeletonTrackingFn = unsafe extern "C" fn(NiteUserTrackerHandle, NiteUserId);
pub type NiteSetSkeletonSmoothingFn =
    unsafe extern "C" fn(NiteUserTrackerHandle, c_float) -> NiteStatus;
pub type NiteRegisterUserTrackerCallbacksFn = unsafe extern "C" fn(
    NiteUserTrackerHandle,
    *mut NiteUserTrackerCallbacks,
    *mut c_void,
) -> NiteStatus;
pub type NiteUnregisterUserTrackerCallbacksFn =
    unsafe extern "C" fn(NiteUserTrackerHandle, *mut NiteUserTrackerCallbacks);
pub type NiteReadUserTrackerFrameFn =
    unsafe extern "C" fn(NiteUserTrackerHandle, *mut *mut NiteUserTrackerFrame) -> NiteStatus;
pub type NiteUserTrackerFrameReleaseFn =
    unsafe extern "C" fn(NiteUserTrackerHandle, *mut NiteUserTrackerFrame) -> NiteStatus;

// Layout of NiTE 2.2's headers on x86-64 Linux (LP64). The double asserts the same.
#[cfg(target_pointer_width = "64")]
const _: () = {
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<NitePoint3f>() == 12);
    assert!(size_of::<NiteQuaternion>() == 16);
    assert!(size_of::<NiteSkeletonJoint>() == 40);
    assert!(offset_of!(NiteSkeletonJoint, position) == 4);
    assert!(offset_of!(NiteSkeletonJoint, position_confidence) == 16);
    assert!(offset_of!(NiteSkeletonJoint, orientation) == 20);
    assert!(offset_of!(NiteSkeletonJoint, orientation_confidence) == 36);
    assert!(size_of::<NiteBoundingBox>() == 24);
    assert!(size_of::<NitePoseData>() == 8);
    assert!(size_of::<NiteSkeleton>() == 604);
    assert!(offset_of!(NiteSkeleton, state) == 600);
    assert!(size_of::<NiteUserData>() == 664);
    assert!(align_of::<NiteUserData>() == 4);
    assert!(offset_of!(NiteUserData, bounding_box) == 4);
    assert!(offset_of!(NiteUserData, center_of_mass) == 28);
    assert!(offset_of!(NiteUserData, state) == 40);
    assert!(offset_of!(NiteUserData, skeleton) == 44);
    assert!(offset_of!(NiteUserData, poses) == 648);
    assert!(size_of::<NiteUserMap>() == 24);
    assert!(size_of::<NitePlane>() == 24);
    assert!(size_of::<NiteUserTrackerFrame>() == 88);
    assert!(offset_of!(NiteUserTrackerFrame, users) == 8);
    assert!(offset_of!(NiteUserTrackerFrame, user_map) == 16);
    assert!(offset_of!(NiteUserTrackerFrame, depth_frame) == 40);
    assert!(offset_of!(NiteUserTrackerFrame, timestamp) == 48);
    assert!(offset_of!(NiteUserTrackerFrame, frame_index) == 56);
    assert!(offset_of!(NiteUserTrackerFrame, floor_confidence) == 60);
    assert!(offset_of!(NiteUserTrackerFrame, floor) == 64);
    assert!(size_of::<NiteUserTrackerCallbacks>() == 8);
    assert!(size_of::<NiteVersion>() == 16);
};
