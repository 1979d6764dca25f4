/*
 * A test double of libNiTE2.so (NiTE 2.2's C API), for moodcast's tests.
 *
 * It exports the NiTE 2.2 entry points moodcast loads (niteInitialize, niteGetVersion,
 * niteInitializeUserTracker[ByDevice], niteStartSkeletonTracking, niteSetSkeletonSmoothing,
 * niteRegisterUserTrackerCallbacks, niteReadUserTrackerFrame, niteUserTrackerFrameRelease,
 * ...) with the structs of NiteCTypes.h laid out as the real headers lay them out (the
 * _Static_asserts below hold the same numbers as moodcast's src/capture/nite_abi.rs), and
 * plays a recorded scene through them the way NiTE2 would:
 *
 *  - like NiTE2 it needs ./NiTE2/s.dat relative to the working directory when a user
 *    tracker is created, and fails with NiTE2's message when it is missing;
 *  - a worker thread per tracker produces a frame every 1/rate_hz s and calls each
 *    registered readyForNextFrame callback; niteReadUserTrackerFrame hands out the newest
 *    frame (reference counted, freed when the last reference is released);
 *  - a user seen for the first time is NEW; its skeleton stays NITE_SKELETON_NONE until
 *    niteStartSkeletonTracking is called for it, then CALIBRATING for calibration_frames
 *    frames (then optionally CALIBRATION_ERROR_HANDS for calibration_error_frames), then
 *    TRACKED with the scene's joints; a user that leaves the scene is reported once with
 *    NITE_USER_STATE_LOST;
 *  - faults: reads that fail for some frames, a device lost mid-stream (no more frames,
 *    every read fails, until the tracker is shut down and created again) and trackers that
 *    fail to be created after the loss.
 *
 * Configuration: ./NiTE2/double.conf (read when a tracker is created), lines of
 *   fixture PATH                  the scene (see make_fixture.py for its format)
 *   rate_hz N                     frames per second (default 30)
 *   calibration_frames N          (default 2)
 *   calibration_error_frames N    (default 0)
 *   read_errors_at K N            reads of scene frames K..K+N-1 fail
 *   lose_device_at K              the device is lost when scene frame K is due
 *   init_failures_after_loss N    the next N tracker creations after the loss fail
 *   expect_uri URI                niteInitializeUserTrackerByDevice checks the device
 *   loop 1                        play the scene again at its end (else: empty frames)
 *
 * Test hooks (not NiTE API): nite_double_frames_alive, nite_double_sessions,
 * nite_double_trackers_alive, nite_double_smoothing, nite_double_skeletons_started,
 * nite_double_by_device_calls, nite_double_trackers_created.
 *
 * Build: cc -shared -fPIC -O1 -pthread -o libNiTE2.so nite_double.c
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pthread.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* ---- NiteCTypes.h / NiteCEnums.h (NiTE 2.2), declared from the header text ---- */

typedef short int NiteUserId;
typedef struct NiteUserTracker *NiteUserTrackerHandle;
typedef int NiteStatus;
enum { NITE_STATUS_OK = 0, NITE_STATUS_ERROR = 1, NITE_STATUS_BAD_USER_ID = 2, NITE_STATUS_OUT_OF_FLOW = 3 };
enum {
    NITE_SKELETON_NONE = 0,
    NITE_SKELETON_CALIBRATING = 1,
    NITE_SKELETON_TRACKED = 2,
    NITE_SKELETON_CALIBRATION_ERROR_NOT_IN_POSE = 3,
    NITE_SKELETON_CALIBRATION_ERROR_HANDS = 4
};
enum { NITE_USER_STATE_VISIBLE = 1, NITE_USER_STATE_NEW = 2, NITE_USER_STATE_LOST = 4 };
#define NITE_JOINT_COUNT 15
#define NITE_POSE_COUNT 2

typedef struct { float x, y, z; } NitePoint3f;
typedef struct { float x, y, z, w; } NiteQuaternion;
typedef struct {
    int jointType;
    NitePoint3f position;
    float positionConfidence;
    NiteQuaternion orientation;
    float orientationConfidence;
} NiteSkeletonJoint;
typedef struct { NitePoint3f min; NitePoint3f max; } NiteBoundingBox;
typedef struct { int type; int state; } NitePoseData;
typedef struct { NiteSkeletonJoint joints[NITE_JOINT_COUNT]; int state; } NiteSkeleton;
typedef struct {
    NiteUserId id;
    NiteBoundingBox boundingBox;
    NitePoint3f centerOfMass;
    int state;
    NiteSkeleton skeleton;
    NitePoseData poses[NITE_POSE_COUNT];
} NiteUserData;
typedef struct { NiteUserId *pixels; int width; int height; int stride; } NiteUserMap;
typedef struct { NitePoint3f point; NitePoint3f normal; } NitePlane;
typedef struct {
    int userCount;
    NiteUserData *pUser;
    NiteUserMap userMap;
    void *pDepthFrame;
    unsigned long long timestamp;
    int frameIndex;
    float floorConfidence;
    NitePlane floor;
} NiteUserTrackerFrame;
typedef void (*OniGeneralCallback)(void *pCookie);
typedef struct { OniGeneralCallback readyForNextFrame; } NiteUserTrackerCallbacks;
typedef struct { int major; int minor; int maintenance; int build; } NiteVersion;

_Static_assert(sizeof(NiteSkeletonJoint) == 40, "NiteSkeletonJoint");
_Static_assert(offsetof(NiteSkeletonJoint, positionConfidence) == 16, "positionConfidence");
_Static_assert(offsetof(NiteSkeletonJoint, orientation) == 20, "orientation");
_Static_assert(offsetof(NiteSkeletonJoint, orientationConfidence) == 36, "orientationConfidence");
_Static_assert(sizeof(NiteSkeleton) == 604, "NiteSkeleton");
_Static_assert(sizeof(NiteUserData) == 664, "NiteUserData");
_Static_assert(offsetof(NiteUserData, boundingBox) == 4, "boundingBox");
_Static_assert(offsetof(NiteUserData, centerOfMass) == 28, "centerOfMass");
_Static_assert(offsetof(NiteUserData, state) == 40, "state");
_Static_assert(offsetof(NiteUserData, skeleton) == 44, "skeleton");
_Static_assert(offsetof(NiteUserData, poses) == 648, "poses");
_Static_assert(sizeof(NiteUserTrackerFrame) == 88, "NiteUserTrackerFrame");
_Static_assert(offsetof(NiteUserTrackerFrame, pUser) == 8, "pUser");
_Static_assert(offsetof(NiteUserTrackerFrame, pDepthFrame) == 40, "pDepthFrame");
_Static_assert(offsetof(NiteUserTrackerFrame, timestamp) == 48, "timestamp");
_Static_assert(offsetof(NiteUserTrackerFrame, frameIndex) == 56, "frameIndex");
_Static_assert(offsetof(NiteUserTrackerFrame, floor) == 64, "floor");
_Static_assert(sizeof(NiteVersion) == 16, "NiteVersion");

/* openni::Device (OpenNI.h, a C++ class): the handle at offset 8, then its DeviceInfo,
 * whose first field is the 256-byte URI. moodcast asserts the same offsets on the layout
 * bindgen generates from OpenNI.h. */
#define OPENNI_DEVICE_HANDLE_OFFSET 8
#define OPENNI_DEVICE_URI_OFFSET 16

/* ---- the scene ---- */

typedef struct {
    NiteUserId id;
    NiteSkeletonJoint joints[NITE_JOINT_COUNT];
} SceneUser;

typedef struct {
    unsigned long long timestamp;
    int user_count;
    SceneUser users[8];
} SceneFrame;

typedef struct {
    char fixture[4096];
    double rate_hz;
    int calibration_frames;
    int calibration_error_frames;
    int read_errors_at, read_errors_count;
    int lose_device_at;
    int init_failures_after_loss;
    char expect_uri[256];
    int loop;
} Config;

/* What a tracker knows about a user. */
typedef struct {
    NiteUserId id;
    int tracking_requested;
    int frames_since_request;
    int seen; /* present in the latest frame */
} TrackedUser;

typedef struct Frame {
    NiteUserTrackerFrame pub; /* first: the pointer handed out is the Frame's */
    int refs;
    int scene_index;
} Frame;

struct NiteUserTracker {
    pthread_t thread;
    int running;
    int lost;
    int frame_counter;
    Frame *latest;
    TrackedUser users[16];
    int user_count;
    float smoothing;
    NiteUserTrackerCallbacks *callbacks[8];
    void *cookies[8];
    int callback_count;
};

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t new_frame = PTHREAD_COND_INITIALIZER;
/* Held while callbacks run, so that after niteUnregisterUserTrackerCallbacks returns no
 * callback is running or will run. */
static pthread_mutex_t callback_lock = PTHREAD_MUTEX_INITIALIZER;

static Config config;
static SceneFrame *scene;
static int scene_len;
/* The world goes on across trackers: a re-created tracker continues where it was. */
static int scene_pos;
static unsigned long long loop_offset_us;
static unsigned long long empty_ts_us;
static int device_lost_pending;
static int init_failures_left;

static int sessions, frames_alive, trackers_alive, trackers_created, skeletons_started, by_device_calls;
static float last_smoothing = -1.0f;

int nite_double_frames_alive(void) { pthread_mutex_lock(&lock); int v = frames_alive; pthread_mutex_unlock(&lock); return v; }
int nite_double_sessions(void) { pthread_mutex_lock(&lock); int v = sessions; pthread_mutex_unlock(&lock); return v; }
int nite_double_trackers_alive(void) { pthread_mutex_lock(&lock); int v = trackers_alive; pthread_mutex_unlock(&lock); return v; }
int nite_double_trackers_created(void) { pthread_mutex_lock(&lock); int v = trackers_created; pthread_mutex_unlock(&lock); return v; }
float nite_double_smoothing(void) { pthread_mutex_lock(&lock); float v = last_smoothing; pthread_mutex_unlock(&lock); return v; }
int nite_double_skeletons_started(void) { pthread_mutex_lock(&lock); int v = skeletons_started; pthread_mutex_unlock(&lock); return v; }
int nite_double_by_device_calls(void) { pthread_mutex_lock(&lock); int v = by_device_calls; pthread_mutex_unlock(&lock); return v; }

static int read_config(void) {
    memset(&config, 0, sizeof config);
    config.rate_hz = 30;
    config.calibration_frames = 2;
    config.read_errors_at = -1;
    config.lose_device_at = -1;
    FILE *f = fopen("NiTE2/double.conf", "r");
    if (!f) {
        fprintf(stderr, "nite_double: cannot read ./NiTE2/double.conf\n");
        return -1;
    }
    char line[4608];
    while (fgets(line, sizeof line, f)) {
        char key[64];
        char value[4096];
        int a, b;
        if (sscanf(line, "%63s", key) != 1 || key[0] == '#') continue;
        if (!strcmp(key, "fixture") && sscanf(line, "%*s %4095s", value) == 1) strcpy(config.fixture, value);
        else if (!strcmp(key, "rate_hz")) sscanf(line, "%*s %lf", &config.rate_hz);
        else if (!strcmp(key, "calibration_frames")) sscanf(line, "%*s %d", &config.calibration_frames);
        else if (!strcmp(key, "calibration_error_frames")) sscanf(line, "%*s %d", &config.calibration_error_frames);
        else if (!strcmp(key, "read_errors_at") && sscanf(line, "%*s %d %d", &a, &b) == 2) {
            config.read_errors_at = a;
            config.read_errors_count = b;
        } else if (!strcmp(key, "lose_device_at")) sscanf(line, "%*s %d", &config.lose_device_at);
        else if (!strcmp(key, "init_failures_after_loss")) sscanf(line, "%*s %d", &config.init_failures_after_loss);
        else if (!strcmp(key, "expect_uri") && sscanf(line, "%*s %255s", value) == 1) strcpy(config.expect_uri, value);
        else if (!strcmp(key, "loop")) sscanf(line, "%*s %d", &config.loop);
    }
    fclose(f);
    if (config.rate_hz <= 0) config.rate_hz = 30;
    return 0;
}

static int load_scene(void) {
    FILE *f = fopen(config.fixture, "r");
    if (!f) {
        fprintf(stderr, "nite_double: cannot open fixture %s: %s\n", config.fixture, strerror(errno));
        return -1;
    }
    free(scene);
    scene = NULL;
    scene_len = 0;
    int cap = 0;
    size_t n = 0;
    char *line = NULL;
    while (getline(&line, &n, f) > 0) {
        if (!strncmp(line, "frame ", 6)) {
            if (scene_len == cap) {
                cap = cap ? cap * 2 : 64;
                scene = realloc(scene, (size_t)cap * sizeof *scene);
            }
            SceneFrame *fr = &scene[scene_len++];
            memset(fr, 0, sizeof *fr);
            fr->timestamp = strtoull(line + 6, NULL, 10);
        } else if (!strncmp(line, "user ", 5) && scene_len > 0) {
            SceneFrame *fr = &scene[scene_len - 1];
            if (fr->user_count == 8) continue;
            SceneUser *u = &fr->users[fr->user_count++];
            char *p = line + 5;
            u->id = (NiteUserId)strtol(p, &p, 10);
            for (int j = 0; j < NITE_JOINT_COUNT; j++) {
                NiteSkeletonJoint *jt = &u->joints[j];
                jt->jointType = j;
                jt->position.x = strtof(p, &p);
                jt->position.y = strtof(p, &p);
                jt->position.z = strtof(p, &p);
                jt->positionConfidence = strtof(p, &p);
                jt->orientation.x = strtof(p, &p);
                jt->orientation.y = strtof(p, &p);
                jt->orientation.z = strtof(p, &p);
                jt->orientation.w = strtof(p, &p);
                jt->orientationConfidence = strtof(p, &p);
            }
        }
    }
    free(line);
    fclose(f);
    return scene_len > 0 ? 0 : -1;
}

static void frame_release_locked(Frame *f) {
    if (--f->refs == 0) {
        free(f->pub.pUser);
        free(f);
        frames_alive--;
    }
}

static TrackedUser *find_user(struct NiteUserTracker *t, NiteUserId id) {
    for (int i = 0; i < t->user_count; i++)
        if (t->users[i].id == id) return &t->users[i];
    return NULL;
}

/* Builds the next frame of tracker `t` from the scene (lock held). */
static Frame *make_frame_locked(struct NiteUserTracker *t) {
    const SceneFrame *sf = NULL;
    unsigned long long ts;
    int index = scene_pos;
    if (scene_pos < scene_len) {
        sf = &scene[scene_pos];
        ts = sf->timestamp + loop_offset_us;
        empty_ts_us = ts;
        scene_pos++;
        if (scene_pos == scene_len && config.loop) {
            loop_offset_us = ts + (unsigned long long)(1e6 / config.rate_hz);
            scene_pos = 0;
        }
    } else {
        empty_ts_us += (unsigned long long)(1e6 / config.rate_hz);
        ts = empty_ts_us;
    }
    Frame *f = calloc(1, sizeof *f);
    f->refs = 1;
    f->scene_index = index;
    f->pub.pUser = calloc(24, sizeof(NiteUserData));
    f->pub.timestamp = ts;
    f->pub.frameIndex = ++t->frame_counter;
    f->pub.floorConfidence = 0.0f;
    frames_alive++;

    for (int i = 0; i < t->user_count; i++) t->users[i].seen = 0;
    int out = 0;
    for (int k = 0; sf && k < sf->user_count; k++) {
        const SceneUser *su = &sf->users[k];
        NiteUserData *ud = &f->pub.pUser[out++];
        ud->id = su->id;
        ud->state = NITE_USER_STATE_VISIBLE;
        TrackedUser *tu = find_user(t, su->id);
        if (!tu && t->user_count < 16) {
            tu = &t->users[t->user_count++];
            memset(tu, 0, sizeof *tu);
            tu->id = su->id;
            ud->state |= NITE_USER_STATE_NEW;
        }
        if (!tu) continue;
        tu->seen = 1;
        ud->centerOfMass = su->joints[8].position;
        ud->skeleton.state = NITE_SKELETON_NONE;
        for (int j = 0; j < NITE_JOINT_COUNT; j++) ud->skeleton.joints[j].jointType = j;
        if (tu->tracking_requested) {
            int n = ++tu->frames_since_request;
            if (n <= config.calibration_frames) {
                ud->skeleton.state = NITE_SKELETON_CALIBRATING;
            } else if (n <= config.calibration_frames + config.calibration_error_frames) {
                ud->skeleton.state = NITE_SKELETON_CALIBRATION_ERROR_HANDS;
            } else {
                ud->skeleton.state = NITE_SKELETON_TRACKED;
                memcpy(ud->skeleton.joints, su->joints, sizeof su->joints);
            }
        }
    }
    /* Users that left: reported once as LOST, then forgotten. */
    for (int i = 0; i < t->user_count;) {
        if (!t->users[i].seen) {
            NiteUserData *ud = &f->pub.pUser[out++];
            ud->id = t->users[i].id;
            ud->state = NITE_USER_STATE_LOST;
            ud->skeleton.state = NITE_SKELETON_NONE;
            t->users[i] = t->users[--t->user_count];
        } else {
            i++;
        }
    }
    f->pub.userCount = out;
    return f;
}

static void *tracker_thread(void *arg) {
    struct NiteUserTracker *t = arg;
    struct timespec period = {0, 0};
    double seconds = 1.0 / config.rate_hz;
    period.tv_sec = (time_t)seconds;
    period.tv_nsec = (long)((seconds - (double)period.tv_sec) * 1e9);
    for (;;) {
        nanosleep(&period, NULL);
        pthread_mutex_lock(&lock);
        if (!t->running) {
            pthread_mutex_unlock(&lock);
            break;
        }
        if (!t->lost && config.lose_device_at >= 0 && scene_pos == config.lose_device_at && !device_lost_pending) {
            fprintf(stderr, "nite_double: device lost at scene frame %d\n", scene_pos);
            t->lost = 1;
            device_lost_pending = 1;
            init_failures_left = config.init_failures_after_loss;
            config.lose_device_at = -1;
        }
        if (t->lost) {
            pthread_mutex_unlock(&lock);
            continue;
        }
        Frame *f = make_frame_locked(t);
        if (t->latest) frame_release_locked(t->latest);
        t->latest = f;
        pthread_cond_broadcast(&new_frame);
        pthread_mutex_unlock(&lock);

        pthread_mutex_lock(&callback_lock);
        for (int i = 0; i < t->callback_count; i++)
            if (t->callbacks[i] && t->callbacks[i]->readyForNextFrame) t->callbacks[i]->readyForNextFrame(t->cookies[i]);
        pthread_mutex_unlock(&callback_lock);
    }
    return NULL;
}

/* ---- NiteCAPI.h ---- */

NiteStatus niteInitialize(void) {
    pthread_mutex_lock(&lock);
    sessions++;
    pthread_mutex_unlock(&lock);
    return NITE_STATUS_OK;
}

void niteShutdown(void) {
    pthread_mutex_lock(&lock);
    if (sessions > 0) sessions--;
    pthread_mutex_unlock(&lock);
}

NiteVersion niteGetVersion(void) {
    NiteVersion v = {2, 2, 0, 11};
    return v;
}

static NiteStatus create_tracker(NiteUserTrackerHandle *out) {
    if (!out) return NITE_STATUS_ERROR;
    if (access("NiTE2/s.dat", R_OK) != 0) {
        char cwd[4096];
        fprintf(stderr, "Could not find data file ./NiTE2/s.dat\ncurrent working directory = %s\n",
                getcwd(cwd, sizeof cwd) ? cwd : "?");
        return NITE_STATUS_ERROR;
    }
    pthread_mutex_lock(&lock);
    if (sessions <= 0) {
        pthread_mutex_unlock(&lock);
        fprintf(stderr, "nite_double: tracker created before niteInitialize\n");
        return NITE_STATUS_ERROR;
    }
    if (device_lost_pending && init_failures_left > 0) {
        init_failures_left--;
        pthread_mutex_unlock(&lock);
        fprintf(stderr, "nite_double: no depth stream (device still gone)\n");
        return NITE_STATUS_ERROR;
    }
    pthread_mutex_unlock(&lock);
    if (!scene) {
        if (read_config() != 0 || load_scene() != 0) return NITE_STATUS_ERROR;
    }
    struct NiteUserTracker *t = calloc(1, sizeof *t);
    t->running = 1;
    pthread_mutex_lock(&lock);
    device_lost_pending = 0;
    trackers_alive++;
    trackers_created++;
    pthread_mutex_unlock(&lock);
    if (pthread_create(&t->thread, NULL, tracker_thread, t) != 0) {
        free(t);
        return NITE_STATUS_ERROR;
    }
    *out = t;
    return NITE_STATUS_OK;
}

NiteStatus niteInitializeUserTracker(NiteUserTrackerHandle *out) {
    return create_tracker(out);
}

NiteStatus niteInitializeUserTrackerByDevice(void *device, NiteUserTrackerHandle *out) {
    pthread_mutex_lock(&lock);
    by_device_calls++;
    pthread_mutex_unlock(&lock);
    if (!device) return NITE_STATUS_ERROR;
    void *handle = *(void **)((char *)device + OPENNI_DEVICE_HANDLE_OFFSET);
    const char *uri = (const char *)device + OPENNI_DEVICE_URI_OFFSET;
    if (!handle || strnlen(uri, 256) == 256) {
        fprintf(stderr, "nite_double: openni::Device without a handle or URI\n");
        return NITE_STATUS_ERROR;
    }
    if (!scene && read_config() != 0) return NITE_STATUS_ERROR;
    if (config.expect_uri[0] && strcmp(uri, config.expect_uri) != 0) {
        fprintf(stderr, "nite_double: device URI '%s', expected '%s'\n", uri, config.expect_uri);
        return NITE_STATUS_ERROR;
    }
    return create_tracker(out);
}

NiteStatus niteShutdownUserTracker(NiteUserTrackerHandle t) {
    if (!t) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    t->running = 0;
    pthread_mutex_unlock(&lock);
    pthread_join(t->thread, NULL);
    pthread_mutex_lock(&lock);
    if (t->latest) frame_release_locked(t->latest);
    trackers_alive--;
    pthread_mutex_unlock(&lock);
    free(t);
    return NITE_STATUS_OK;
}

NiteStatus niteStartSkeletonTracking(NiteUserTrackerHandle t, NiteUserId id) {
    if (!t) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    TrackedUser *u = find_user(t, id);
    NiteStatus s = NITE_STATUS_BAD_USER_ID;
    if (u) {
        if (!u->tracking_requested) skeletons_started++;
        u->tracking_requested = 1;
        s = NITE_STATUS_OK;
    }
    pthread_mutex_unlock(&lock);
    return s;
}

void niteStopSkeletonTracking(NiteUserTrackerHandle t, NiteUserId id) {
    if (!t) return;
    pthread_mutex_lock(&lock);
    TrackedUser *u = find_user(t, id);
    if (u) {
        u->tracking_requested = 0;
        u->frames_since_request = 0;
    }
    pthread_mutex_unlock(&lock);
}

int niteIsSkeletonTracking(NiteUserTrackerHandle t, NiteUserId id) {
    pthread_mutex_lock(&lock);
    TrackedUser *u = t ? find_user(t, id) : NULL;
    int v = u && u->tracking_requested;
    pthread_mutex_unlock(&lock);
    return v;
}

NiteStatus niteSetSkeletonSmoothing(NiteUserTrackerHandle t, float factor) {
    if (!t || !(factor >= 0.0f && factor <= 1.0f)) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    t->smoothing = factor;
    last_smoothing = factor;
    pthread_mutex_unlock(&lock);
    return NITE_STATUS_OK;
}

NiteStatus niteGetSkeletonSmoothing(NiteUserTrackerHandle t, float *factor) {
    if (!t || !factor) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    *factor = t->smoothing;
    pthread_mutex_unlock(&lock);
    return NITE_STATUS_OK;
}

NiteStatus niteRegisterUserTrackerCallbacks(NiteUserTrackerHandle t, NiteUserTrackerCallbacks *cb, void *cookie) {
    if (!t || !cb) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&callback_lock);
    NiteStatus s = NITE_STATUS_ERROR;
    if (t->callback_count < 8) {
        t->callbacks[t->callback_count] = cb;
        t->cookies[t->callback_count] = cookie;
        t->callback_count++;
        s = NITE_STATUS_OK;
    }
    pthread_mutex_unlock(&callback_lock);
    return s;
}

void niteUnregisterUserTrackerCallbacks(NiteUserTrackerHandle t, NiteUserTrackerCallbacks *cb) {
    if (!t) return;
    pthread_mutex_lock(&callback_lock);
    for (int i = 0; i < t->callback_count; i++) {
        if (t->callbacks[i] == cb) {
            t->callbacks[i] = t->callbacks[t->callback_count - 1];
            t->cookies[i] = t->cookies[t->callback_count - 1];
            t->callback_count--;
            break;
        }
    }
    pthread_mutex_unlock(&callback_lock);
}

NiteStatus niteReadUserTrackerFrame(NiteUserTrackerHandle t, NiteUserTrackerFrame **out) {
    if (!t || !out) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    struct timespec deadline;
    clock_gettime(CLOCK_REALTIME, &deadline);
    deadline.tv_sec += 1;
    while (!t->latest && !t->lost) {
        if (pthread_cond_timedwait(&new_frame, &lock, &deadline) == ETIMEDOUT) break;
    }
    Frame *f = t->latest;
    int failing = f && config.read_errors_at >= 0 && f->scene_index >= config.read_errors_at &&
                  f->scene_index < config.read_errors_at + config.read_errors_count;
    if (t->lost || !f || failing) {
        pthread_mutex_unlock(&lock);
        return NITE_STATUS_ERROR;
    }
    f->refs++;
    *out = &f->pub;
    pthread_mutex_unlock(&lock);
    return NITE_STATUS_OK;
}

NiteStatus niteUserTrackerFrameAddRef(NiteUserTrackerHandle t, NiteUserTrackerFrame *frame) {
    if (!t || !frame) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    ((Frame *)frame)->refs++;
    pthread_mutex_unlock(&lock);
    return NITE_STATUS_OK;
}

NiteStatus niteUserTrackerFrameRelease(NiteUserTrackerHandle t, NiteUserTrackerFrame *frame) {
    if (!t || !frame) return NITE_STATUS_ERROR;
    pthread_mutex_lock(&lock);
    frame_release_locked((Frame *)frame);
    pthread_mutex_unlock(&lock);
    return NITE_STATUS_OK;
}
