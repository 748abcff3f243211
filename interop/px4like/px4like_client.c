/*
 * px4like_client: a stand-in for PX4's uxrce_dds_client, for comshift's interop suite.
 *
 * Written for this suite on eProsima Micro-XRCE-DDS-Client v2.4.3. It does what PX4 v1.17's
 * src/modules/uxrce_dds_client does where a DDS peer can tell the difference:
 *
 *  - session: UDP transport to the Agent, ping first, one session with a non-zero key, the four
 *    streams (reliable out/in for entity creation, best-effort out/in for data);
 *  - participant by XML, named "<ns>/px4_micro_xrce_dds" (optionally PX4's localhost-only
 *    transport profile, UXRCE_DDS_PTCFG=1), domain from --domain;
 *  - topics "rt/[<ns>/]fmu/<out|in>/<name>[_v<MESSAGE_VERSION>]" with ROS 2's type names
 *    "px4_msgs::msg::dds_::<Type>_"; data writers BEST_EFFORT / TRANSIENT_LOCAL / KEEP_LAST depth
 *    0, data readers BEST_EFFORT / VOLATILE / KEEP_LAST depth 2 x the uORB queue length, all by
 *    binary (uxr_buffer_create_*_bin) requests, as PX4's utilities.hpp does; readers, then time
 *    sync, then writers, then one request_data with unlimited samples per reader;
 *  - payloads laid out as PX4's generated ucdr code lays them out: each field memcpy'd at its
 *    natural alignment (at most 8) counted from the payload start (XCDR1, little endian), in the
 *    .msg's field order (px4_msgs release/1.17, 86d8239);
 *  - time sync (UXRCE_DDS_SYNCT=1, --synct 1): uxr_sync_session before the writers and every
 *    second, with PX4's on_time rule offset = (t_originate + t_now - 2 t_agent_transmit) / 2
 *    (this clock minus the Agent's) and session->time_offset = -offset; outgoing fields named
 *    timestamp or timestamp_sample get + time_offset (into the Agent's clock), incoming ones
 *    PX4's rule: 0 -> now, else min(ts - time_offset, now) in uint64 arithmetic (a stamp from
 *    an earlier clock wraps and is clamped to now). With --synct 0 the offset is 0 (PX4's
 *    on_time_no_sync);
 *  - the clock: hrt_absolute_time() is CLOCK_MONOTONIC since this program started, plus 1 s (PX4
 *    POSIX counts from its start); the Client library's uxr_nanos() is routed to it
 *    (-DUCLIENT_PX4LIKE_HRT, see interop/build.sh), as PX4's fork of the Client does.
 *
 * The vehicle behind it is a stub, ours (not PX4's commander): odometry at 100 Hz and
 * vehicle_status at 5 Hz (the rate_limit of PX4 v1.17's dds_topics.yaml), with fixed values the
 * tests check; every vehicle_command for system 1 is answered with a vehicle_command_ack:
 * arm/disarm accepted, DO_SET_MODE offboard accepted only while offboard_control_mode has
 * arrived in the last 0.5 s (else TEMPORARILY_REJECTED), auto-loiter and land accepted, anything
 * else UNSUPPORTED. Two test hooks: --deny arm|offboard|hold|land answers that command DENIED
 * (a hand-made denying ack; the state does not change), and --odometry-stop-after-arm S stops the
 * odometry S seconds after the vehicle armed (a vehicle whose estimator went silent).
 *
 * Output: one JSON object per line on stdout ("ev": "sync", "tx", "rx", "ack", "ready",
 * "summary"); diagnostics on stderr. Exits after --duration seconds or on SIGINT/SIGTERM.
 */
#define _POSIX_C_SOURCE 200809L
#include <uxr/client/client.h>
#include <uxr/client/util/ping.h>
#include <ucdr/microcdr.h>

#include <inttypes.h>
#include <math.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---------------------------------------------------------------------------------------------
 * clock
 * ------------------------------------------------------------------------------------------- */
static int64_t g_mono_start_ns;

static int64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* PX4's hrt_absolute_time() [us] */
static uint64_t hrt_absolute_time(void)
{
    return (uint64_t)((mono_ns() - g_mono_start_ns) / 1000) + 1000000ULL;
}

/* uxr_nanos() of the Client library (the UCLIENT_PX4LIKE_HRT hook) */
int64_t px4like_hrt_nanos(void)
{
    return (int64_t)hrt_absolute_time() * 1000;
}

static int64_t epoch_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * 1000000LL + ts.tv_nsec / 1000;
}

/* ---------------------------------------------------------------------------------------------
 * XCDR1 payloads laid out as PX4's generated ucdr code does
 * ------------------------------------------------------------------------------------------- */
#define MAX_TOPIC_SIZE 512

typedef struct {
    uint8_t b[MAX_TOPIC_SIZE];
    size_t n;
    bool ok;
} Buf;

static void put(Buf *w, const void *p, size_t size, size_t count)
{
    while (w->n % size) {
        w->b[w->n++] = 0;
    }
    if (w->n + size * count > sizeof(w->b)) {
        w->ok = false;
        return;
    }
    memcpy(w->b + w->n, p, size * count);
    w->n += size * count;
}

static void get(Buf *r, void *p, size_t size, size_t count)
{
    while (r->n % size) {
        r->n++;
    }
    if (r->n + size * count > sizeof(r->b)) {
        r->ok = false;
        memset(p, 0, size * count);
        return;
    }
    memcpy(p, r->b + r->n, size * count);
    r->n += size * count;
}

#define PUT(w, v) put((w), &(v), sizeof(v), 1)
#define PUTA(w, a) put((w), (a), sizeof((a)[0]), sizeof(a) / sizeof((a)[0]))
#define GET(r, v) get((r), &(v), sizeof(v), 1)
#define GETA(r, a) get((r), (a), sizeof((a)[0]), sizeof(a) / sizeof((a)[0]))

/* time offset [us] into the Agent's clock: session->time_offset / 1000 */
static int64_t g_time_offset_us;

static void put_stamp(Buf *w, uint64_t ts)
{
    uint64_t adjusted = ts + (uint64_t)g_time_offset_us; /* PX4: topic.timestamp + time_offset */
    PUT(w, adjusted);
}

typedef struct {
    uint64_t raw;       /* as it came over DDS */
    uint64_t converted; /* after PX4's rule */
    uint64_t now;       /* hrt_absolute_time() when converted */
} Stamp;

static Stamp get_stamp(Buf *r)
{
    Stamp s;
    GET(r, s.raw);
    s.now = hrt_absolute_time();
    if (s.raw == 0) {
        s.converted = s.now;
    } else {
        uint64_t t = s.raw - (uint64_t)g_time_offset_us; /* wraps like PX4's uint64_t */
        s.converted = t < s.now ? t : s.now;
    }
    return s;
}

/* ---- fmu/out: VehicleOdometry (v0), VehicleStatus (v1), VehicleCommandAck (v0) ------------ */
typedef struct {
    uint64_t timestamp, timestamp_sample;
    uint8_t pose_frame;
    float position[3], q[4];
    uint8_t velocity_frame;
    float velocity[3], angular_velocity[3];
    float position_variance[3], orientation_variance[3], velocity_variance[3];
    uint8_t reset_counter;
    int8_t quality;
} VehicleOdometry;

static void ser_odometry(Buf *w, const VehicleOdometry *m)
{
    put_stamp(w, m->timestamp);
    put_stamp(w, m->timestamp_sample);
    PUT(w, m->pose_frame);
    PUTA(w, m->position);
    PUTA(w, m->q);
    PUT(w, m->velocity_frame);
    PUTA(w, m->velocity);
    PUTA(w, m->angular_velocity);
    PUTA(w, m->position_variance);
    PUTA(w, m->orientation_variance);
    PUTA(w, m->velocity_variance);
    PUT(w, m->reset_counter);
    PUT(w, m->quality);
}

typedef struct {
    uint64_t timestamp, armed_time, takeoff_time;
    uint8_t arming_state, latest_arming_reason, latest_disarming_reason;
    uint64_t nav_state_timestamp;
    uint8_t nav_state_user_intention, nav_state, executor_in_charge;
    uint32_t valid_nav_states_mask, can_set_nav_states_mask;
    uint16_t failure_detector_status;
    uint8_t hil_state, vehicle_type;
    bool failsafe, failsafe_and_user_took_over;
    uint8_t failsafe_defer_state;
    bool gcs_connection_lost;
    uint8_t gcs_connection_lost_counter;
    bool high_latency_data_link_lost, is_vtol, is_vtol_tailsitter, in_transition_mode,
         in_transition_to_fw;
    uint8_t system_type, system_id, component_id;
    bool safety_button_available, safety_off, power_input_valid, usb_connected,
         open_drone_id_system_present, open_drone_id_system_healthy, parachute_system_present,
         parachute_system_healthy, rc_calibration_in_progress, calibration_enabled,
         pre_flight_checks_pass;
} VehicleStatus;

static void ser_status(Buf *w, const VehicleStatus *m)
{
    put_stamp(w, m->timestamp);
    PUT(w, m->armed_time);      /* not named timestamp*: PX4 leaves it alone */
    PUT(w, m->takeoff_time);
    PUT(w, m->arming_state);
    PUT(w, m->latest_arming_reason);
    PUT(w, m->latest_disarming_reason);
    PUT(w, m->nav_state_timestamp);
    PUT(w, m->nav_state_user_intention);
    PUT(w, m->nav_state);
    PUT(w, m->executor_in_charge);
    PUT(w, m->valid_nav_states_mask);
    PUT(w, m->can_set_nav_states_mask);
    PUT(w, m->failure_detector_status);
    PUT(w, m->hil_state);
    PUT(w, m->vehicle_type);
    PUT(w, m->failsafe);
    PUT(w, m->failsafe_and_user_took_over);
    PUT(w, m->failsafe_defer_state);
    PUT(w, m->gcs_connection_lost);
    PUT(w, m->gcs_connection_lost_counter);
    PUT(w, m->high_latency_data_link_lost);
    PUT(w, m->is_vtol);
    PUT(w, m->is_vtol_tailsitter);
    PUT(w, m->in_transition_mode);
    PUT(w, m->in_transition_to_fw);
    PUT(w, m->system_type);
    PUT(w, m->system_id);
    PUT(w, m->component_id);
    PUT(w, m->safety_button_available);
    PUT(w, m->safety_off);
    PUT(w, m->power_input_valid);
    PUT(w, m->usb_connected);
    PUT(w, m->open_drone_id_system_present);
    PUT(w, m->open_drone_id_system_healthy);
    PUT(w, m->parachute_system_present);
    PUT(w, m->parachute_system_healthy);
    PUT(w, m->rc_calibration_in_progress);
    PUT(w, m->calibration_enabled);
    PUT(w, m->pre_flight_checks_pass);
}

typedef struct {
    uint64_t timestamp;
    uint32_t command;
    uint8_t result, result_param1;
    int32_t result_param2;
    uint8_t target_system;
    uint16_t target_component;
    bool from_external;
} VehicleCommandAck;

static void ser_ack(Buf *w, const VehicleCommandAck *m)
{
    put_stamp(w, m->timestamp);
    PUT(w, m->command);
    PUT(w, m->result);
    PUT(w, m->result_param1);
    PUT(w, m->result_param2);
    PUT(w, m->target_system);
    PUT(w, m->target_component);
    PUT(w, m->from_external);
}

/* ---- fmu/in: the topics comshift writes -------------------------------------------------- */
static void json_number(double x, int digits)
{
    if (isnan(x)) {
        printf("NaN"); /* Python's json reads NaN and Infinity */
    } else if (isinf(x)) {
        printf(x > 0 ? "Infinity" : "-Infinity");
    } else {
        printf("%.*g", digits, x);
    }
}

static void json_floats(const char *name, const float *v, size_t n)
{
    printf(",\"%s\":[", name);
    for (size_t i = 0; i < n; i++) {
        if (i) {
            printf(",");
        }
        json_number((double)v[i], 9);
    }
    printf("]");
}

static void json_field(const char *name, double x, int digits)
{
    printf(",\"%s\":", name);
    json_number(x, digits);
}

static void json_stamp(const char *name, Stamp s)
{
    printf(",\"%s\":{\"raw\":%" PRIu64 ",\"px4\":%" PRIu64 ",\"now\":%" PRIu64 ",\"clamped\":%s}",
           name, s.raw, s.converted, s.now, s.converted == s.now ? "true" : "false");
}

static void rx_head(const char *topic, size_t len)
{
    printf("{\"ev\":\"rx\",\"topic\":\"%s\",\"len\":%zu,\"epoch_us\":%" PRId64
           ",\"offset_us\":%" PRId64, topic, len, epoch_us(), g_time_offset_us);
}

static bool de_actuator_motors(Buf *r)
{
    Stamp t = get_stamp(r), ts = get_stamp(r);
    uint16_t reversible_flags;
    float control[12];
    GET(r, reversible_flags);
    GETA(r, control);
    if (!r->ok) {
        return false;
    }
    rx_head("actuator_motors", r->n);
    json_stamp("timestamp", t);
    json_stamp("timestamp_sample", ts);
    printf(",\"reversible_flags\":%u", reversible_flags);
    json_floats("control", control, 12);
    printf("}\n");
    return true;
}

static bool de_actuator_servos(Buf *r)
{
    Stamp t = get_stamp(r), ts = get_stamp(r);
    float control[8];
    GETA(r, control);
    if (!r->ok) {
        return false;
    }
    rx_head("actuator_servos", r->n);
    json_stamp("timestamp", t);
    json_stamp("timestamp_sample", ts);
    json_floats("control", control, 8);
    printf("}\n");
    return true;
}

static uint64_t g_last_offboard_hrt;

static bool de_offboard_control_mode(Buf *r)
{
    Stamp t = get_stamp(r);
    bool f[7];
    GETA(r, f);
    if (!r->ok) {
        return false;
    }
    g_last_offboard_hrt = t.converted;
    rx_head("offboard_control_mode", r->n);
    json_stamp("timestamp", t);
    const char *names[7] = {"position", "velocity", "acceleration", "attitude", "body_rate",
                            "thrust_and_torque", "direct_actuator"};
    for (int i = 0; i < 7; i++) {
        printf(",\"%s\":%s", names[i], f[i] ? "true" : "false");
    }
    printf("}\n");
    return true;
}

static bool de_trajectory_setpoint(Buf *r)
{
    Stamp t = get_stamp(r);
    float position[3], velocity[3], acceleration[3], jerk[3], yaw, yawspeed;
    GETA(r, position);
    GETA(r, velocity);
    GETA(r, acceleration);
    GETA(r, jerk);
    GET(r, yaw);
    GET(r, yawspeed);
    if (!r->ok) {
        return false;
    }
    rx_head("trajectory_setpoint", r->n);
    json_stamp("timestamp", t);
    json_floats("position", position, 3);
    json_floats("velocity", velocity, 3);
    json_floats("acceleration", acceleration, 3);
    json_floats("jerk", jerk, 3);
    json_floats("yaw", &yaw, 1);
    json_floats("yawspeed", &yawspeed, 1);
    printf("}\n");
    return true;
}

typedef struct {
    float param1, param2, param3, param4;
    double param5, param6;
    float param7;
    uint32_t command;
    uint8_t target_system, target_component, source_system;
    uint16_t source_component;
    uint8_t confirmation;
    bool from_external;
} VehicleCommand;

static void handle_command(const VehicleCommand *c);

static bool de_vehicle_command(Buf *r)
{
    Stamp t = get_stamp(r);
    VehicleCommand c;
    GET(r, c.param1);
    GET(r, c.param2);
    GET(r, c.param3);
    GET(r, c.param4);
    GET(r, c.param5);
    GET(r, c.param6);
    GET(r, c.param7);
    GET(r, c.command);
    GET(r, c.target_system);
    GET(r, c.target_component);
    GET(r, c.source_system);
    GET(r, c.source_component);
    GET(r, c.confirmation);
    GET(r, c.from_external);
    if (!r->ok) {
        return false;
    }
    rx_head("vehicle_command", r->n);
    json_stamp("timestamp", t);
    printf(",\"command\":%" PRIu32, c.command);
    json_field("param1", (double)c.param1, 9);
    json_field("param2", (double)c.param2, 9);
    json_field("param3", (double)c.param3, 9);
    json_field("param4", (double)c.param4, 9);
    json_field("param5", c.param5, 17);
    json_field("param6", c.param6, 17);
    json_field("param7", (double)c.param7, 9);
    printf(",\"target_system\":%u,\"target_component\":%u,\"source_system\":%u"
           ",\"source_component\":%u,\"confirmation\":%u,\"from_external\":%s}\n",
           c.target_system, c.target_component, c.source_system, c.source_component,
           c.confirmation, c.from_external ? "true" : "false");
    handle_command(&c);
    return true;
}

/* ---------------------------------------------------------------------------------------------
 * topics
 * ------------------------------------------------------------------------------------------- */
typedef struct {
    const char *name; /* uORB name */
    const char *type; /* px4_msgs type */
    uint32_t version; /* MESSAGE_VERSION of the .msg */
    uint16_t queue;   /* ORB_QUEUE_LENGTH (1 when the .msg has none) */
    bool (*de)(Buf *);
    uxrObjectId id;
    uint32_t count;
} Topic;

static Topic g_out[] = {
    {"vehicle_odometry", "VehicleOdometry", 0, 1, NULL, {0}, 0},
    {"vehicle_status", "VehicleStatus", 1, 1, NULL, {0}, 0},
    {"vehicle_command_ack", "VehicleCommandAck", 0, 4, NULL, {0}, 0},
};
enum { OUT_ODOMETRY, OUT_STATUS, OUT_ACK, N_OUT };

static Topic g_in[] = {
    {"offboard_control_mode", "OffboardControlMode", 0, 1, de_offboard_control_mode, {0}, 0},
    {"trajectory_setpoint", "TrajectorySetpoint", 0, 1, de_trajectory_setpoint, {0}, 0},
    {"actuator_motors", "ActuatorMotors", 0, 1, de_actuator_motors, {0}, 0},
    {"actuator_servos", "ActuatorServos", 0, 1, de_actuator_servos, {0}, 0},
    {"vehicle_command", "VehicleCommand", 0, 8, de_vehicle_command, {0}, 0},
};
#define N_IN (sizeof(g_in) / sizeof(g_in[0]))

static const char *g_ns; /* NULL: none */

static void topic_name(char *out, size_t size, const char *dir, const Topic *t)
{
    char ver[16] = "";
    if (t->version) {
        snprintf(ver, sizeof(ver), "_v%" PRIu32, t->version);
    }
    if (g_ns) {
        snprintf(out, size, "rt/%s/fmu/%s/%s%s", g_ns, dir, t->name, ver);
    } else {
        snprintf(out, size, "rt/fmu/%s/%s%s", dir, t->name, ver);
    }
}

/* ---------------------------------------------------------------------------------------------
 * session
 * ------------------------------------------------------------------------------------------- */
#define STREAM_HISTORY 4
#define BUFFER_SIZE (UXR_CONFIG_UDP_TRANSPORT_MTU * STREAM_HISTORY)

static uxrSession g_session;
static uxrStreamId g_reliable_out, g_best_effort_out, g_best_effort_in;
static volatile sig_atomic_t g_stop;
static bool g_synct = true;
static uint32_t g_syncs;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

/* PX4's on_time(): offset of this clock from the Agent's, per sync reply */
static void on_time(uxrSession *session, int64_t current_time, int64_t received_timestamp,
                    int64_t transmit_timestamp, int64_t originate_timestamp, void *args)
{
    (void)args;
    (void)received_timestamp;
    if (!g_synct) {
        session->time_offset = 0;
        return;
    }
    int64_t now_us = current_time / 1000;
    int64_t offset_us = (originate_timestamp / 1000 + now_us - (transmit_timestamp / 1000) * 2) / 2;
    int64_t rtt_us = now_us - originate_timestamp / 1000;
    session->time_offset = -offset_us * 1000;
    g_time_offset_us = session->time_offset / 1000;
    g_syncs++;
    printf("{\"ev\":\"sync\",\"n\":%" PRIu32 ",\"time_offset_us\":%" PRId64 ",\"rtt_us\":%" PRId64
           ",\"hrt_us\":%" PRIu64 ",\"epoch_us\":%" PRId64 "}\n",
           g_syncs, g_time_offset_us, rtt_us, hrt_absolute_time(), epoch_us());
    fflush(stdout);
}

static void on_topic(uxrSession *session, uxrObjectId object_id, uint16_t request_id,
                     uxrStreamId stream_id, struct ucdrBuffer *ub, uint16_t length, void *args)
{
    (void)session;
    (void)request_id;
    (void)stream_id;
    (void)args;
    for (size_t i = 0; i < N_IN; i++) {
        if (g_in[i].id.id == object_id.id) {
            Buf r = {.n = 0, .ok = true};
            size_t n = length < sizeof(r.b) ? length : sizeof(r.b);
            ucdr_deserialize_array_uint8_t(ub, r.b, n);
            if (length < sizeof(r.b)) {
                memset(r.b + n, 0, sizeof(r.b) - n);
            }
            if (g_in[i].de(&r)) {
                g_in[i].count++;
            } else {
                fprintf(stderr, "px4like: short %s sample (%u bytes)\n", g_in[i].name, length);
            }
            fflush(stdout);
            return;
        }
    }
    fprintf(stderr, "px4like: sample for unknown object id %u\n", object_id.id);
}

static bool run_requests(uint16_t *req, size_t n, const char *what)
{
    uint8_t status[4] = {0};
    if (!uxr_run_session_until_all_status(&g_session, 1000, req, status, n)) {
        fprintf(stderr, "px4like: create entities failed: %s:", what);
        for (size_t i = 0; i < n; i++) {
            fprintf(stderr, " %u", status[i]);
        }
        fprintf(stderr, "\n");
        return false;
    }
    return true;
}

static bool create_writer(uxrObjectId participant, uint16_t id, Topic *t)
{
    char name[128];
    char type[96];
    topic_name(name, sizeof(name), "out", t);
    snprintf(type, sizeof(type), "px4_msgs::msg::dds_::%s_", t->type);
    uxrObjectId topic = uxr_object_id(id, UXR_TOPIC_ID);
    uxrObjectId pub = uxr_object_id(id, UXR_PUBLISHER_ID);
    t->id = uxr_object_id(id, UXR_DATAWRITER_ID);
    uxrQoS_t qos = {
        .durability = UXR_DURABILITY_TRANSIENT_LOCAL,
        .reliability = UXR_RELIABILITY_BEST_EFFORT,
        .history = UXR_HISTORY_KEEP_LAST,
        .depth = 0,
    };
    uint16_t req[3] = {
        uxr_buffer_create_topic_bin(&g_session, g_reliable_out, topic, participant, name, type,
                                    UXR_REPLACE),
        uxr_buffer_create_publisher_bin(&g_session, g_reliable_out, pub, participant, UXR_REPLACE),
        uxr_buffer_create_datawriter_bin(&g_session, g_reliable_out, t->id, pub, topic, qos,
                                         UXR_REPLACE),
    };
    if (!run_requests(req, 3, name)) {
        return false;
    }
    fprintf(stderr, "px4like: data writer %s (%s)\n", name, type);
    return true;
}

static bool create_reader(uxrObjectId participant, uint16_t index, Topic *t)
{
    char name[128];
    char type[96];
    topic_name(name, sizeof(name), "in", t);
    snprintf(type, sizeof(type), "px4_msgs::msg::dds_::%s_", t->type);
    uint16_t id = index + (65535U / 32U) + 1; /* PX4: the second half of the id space */
    uxrObjectId topic = uxr_object_id(id, UXR_TOPIC_ID);
    uxrObjectId sub = uxr_object_id(id, UXR_SUBSCRIBER_ID);
    t->id = uxr_object_id(id, UXR_DATAREADER_ID);
    uxrQoS_t qos = {
        .durability = UXR_DURABILITY_VOLATILE,
        .reliability = UXR_RELIABILITY_BEST_EFFORT,
        .history = UXR_HISTORY_KEEP_LAST,
        .depth = (uint16_t)(t->queue * 2),
    };
    uint16_t req[3] = {
        uxr_buffer_create_topic_bin(&g_session, g_reliable_out, topic, participant, name, type,
                                    UXR_REPLACE),
        uxr_buffer_create_subscriber_bin(&g_session, g_reliable_out, sub, participant, UXR_REPLACE),
        uxr_buffer_create_datareader_bin(&g_session, g_reliable_out, t->id, sub, topic, qos,
                                         UXR_REPLACE),
    };
    if (!run_requests(req, 3, name)) {
        return false;
    }
    uxrDeliveryControl delivery = {0};
    delivery.max_samples = UXR_MAX_SAMPLES_UNLIMITED;
    uxr_buffer_request_data(&g_session, g_reliable_out, t->id, g_best_effort_in, &delivery);
    fprintf(stderr, "px4like: data reader %s (%s), depth %u\n", name, type, qos.depth);
    return true;
}

static bool publish(Topic *t, const Buf *w)
{
    ucdrBuffer ub;
    if (!w->ok || t->id.id == 0) {
        return false;
    }
    if (uxr_prepare_output_stream(&g_session, g_best_effort_out, t->id, &ub, (uint32_t)w->n)
        == UXR_INVALID_REQUEST_ID) {
        return false;
    }
    ucdr_serialize_array_uint8_t(&ub, w->b, w->n);
    uxr_flash_output_streams(&g_session);
    t->count++;
    return true;
}

/* ---------------------------------------------------------------------------------------------
 * the vehicle stub
 * ------------------------------------------------------------------------------------------- */
enum {
    ARMING_STATE_DISARMED = 1,
    ARMING_STATE_ARMED = 2,
    NAV_POSCTL = 2,
    NAV_AUTO_LOITER = 4,
    NAV_OFFBOARD = 14,
    NAV_AUTO_LAND = 18,
    CMD_NAV_LAND = 21,
    CMD_DO_SET_MODE = 176,
    CMD_ARM_DISARM = 400,
    RESULT_ACCEPTED = 0,
    RESULT_TEMPORARILY_REJECTED = 1,
    RESULT_DENIED = 2,
    RESULT_UNSUPPORTED = 3,
};

static VehicleStatus g_status;
static const char *g_deny; /* --deny: "arm", "offboard", "hold" or "land"; NULL: none */

/* The name of a command as --deny spells it ("" for the others). */
static const char *command_name(const VehicleCommand *c)
{
    int main_mode = (int)lroundf(c->param2), sub_mode = (int)lroundf(c->param3);
    switch (c->command) {
    case CMD_ARM_DISARM:
        return c->param1 >= 0.5f ? "arm" : "disarm";
    case CMD_DO_SET_MODE:
        return main_mode == 6 ? "offboard" : (main_mode == 4 && sub_mode == 3) ? "hold" : "";
    case CMD_NAV_LAND:
        return "land";
    default:
        return "";
    }
}

static void handle_command(const VehicleCommand *c)
{
    if (c->target_system != g_status.system_id && c->target_system != 0) {
        return; /* not for us: PX4 does not answer either */
    }
    uint64_t now = hrt_absolute_time();
    uint8_t result = RESULT_UNSUPPORTED;
    bool denied = g_deny && !strcmp(g_deny, command_name(c));
    switch (denied ? 0u : c->command) {
    case CMD_ARM_DISARM:
        g_status.arming_state = c->param1 >= 0.5f ? ARMING_STATE_ARMED : ARMING_STATE_DISARMED;
        if (c->param1 >= 0.5f) {
            g_status.armed_time = now;
        }
        result = RESULT_ACCEPTED;
        break;
    case CMD_DO_SET_MODE: {
        int main_mode = (int)lroundf(c->param2), sub_mode = (int)lroundf(c->param3);
        if (main_mode == 6) {
            bool signal = g_last_offboard_hrt && now - g_last_offboard_hrt < 500000;
            result = signal ? RESULT_ACCEPTED : RESULT_TEMPORARILY_REJECTED;
            if (signal) {
                g_status.nav_state = NAV_OFFBOARD;
            }
        } else if (main_mode == 4 && sub_mode == 3) {
            g_status.nav_state = NAV_AUTO_LOITER;
            result = RESULT_ACCEPTED;
        }
        break;
    }
    case CMD_NAV_LAND:
        g_status.nav_state = NAV_AUTO_LAND;
        result = RESULT_ACCEPTED;
        break;
    default:
        result = denied ? RESULT_DENIED : RESULT_UNSUPPORTED;
        break;
    }
    if (result == RESULT_ACCEPTED) {
        g_status.nav_state_timestamp = now;
        g_status.nav_state_user_intention = g_status.nav_state;
    }
    VehicleCommandAck ack = {
        .timestamp = now,
        .command = c->command,
        .result = result,
        .result_param1 = 0,
        .result_param2 = 0,
        .target_system = c->source_system,
        .target_component = c->source_component,
        .from_external = false,
    };
    Buf w = {.n = 0, .ok = true};
    ser_ack(&w, &ack);
    bool sent = publish(&g_out[OUT_ACK], &w);
    printf("{\"ev\":\"ack\",\"command\":%" PRIu32 ",\"result\":%u,\"target_system\":%u"
           ",\"target_component\":%u,\"timestamp\":%" PRIu64 ",\"sent\":%s}\n",
           ack.command, ack.result, ack.target_system, ack.target_component, ack.timestamp,
           sent ? "true" : "false");
    /* the status follows a change at once, as commander publishes it */
    g_status.timestamp = now;
    w = (Buf){.n = 0, .ok = true};
    ser_status(&w, &g_status);
    publish(&g_out[OUT_STATUS], &w);
}

/* The odometry the stub sends (the tests check these values). */
static const VehicleOdometry ODOMETRY_TEMPLATE = {
    .pose_frame = 1, /* POSE_FRAME_NED */
    .position = {1.5f, -2.25f, -3.125f},
    /* yaw 0.5 rad about NED z: (cos 0.25, 0, 0, sin 0.25) */
    .q = {0.968912422f, 0.0f, 0.0f, 0.247403959f},
    .velocity_frame = 1, /* VELOCITY_FRAME_NED */
    .velocity = {0.25f, -0.5f, 0.125f},
    .angular_velocity = {0.01f, -0.02f, 0.03f},
    .position_variance = {0.001f, 0.002f, 0.003f},
    .orientation_variance = {0.0004f, 0.0005f, 0.0006f},
    .velocity_variance = {0.007f, 0.008f, 0.009f},
    .reset_counter = 7,
    .quality = 100,
};
#define ODOMETRY_SAMPLE_AGE_US 2000 /* timestamp_sample = timestamp - this */

static void usage(void)
{
    fprintf(stderr,
            "usage: px4like_client [--ip A] [--port P] [--key K] [--domain D] [--ns NS]\n"
            "                      [--synct 0|1] [--localhost-only 0|1] [--duration S]\n"
            "                      [--deny arm|offboard|hold|land] [--odometry-stop-after-arm S]\n");
}

int main(int argc, char **argv)
{
    const char *ip = "127.0.0.1", *port = "8888";
    uint32_t key = 0xC0FFEE01u;
    uint16_t domain = 0;
    bool localhost_only = false;
    double duration_s = 10.0, odometry_stop_s = -1.0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            usage();
            return 2;
        }
        if (!strcmp(a, "--ip")) {
            ip = v;
        } else if (!strcmp(a, "--port")) {
            port = v;
        } else if (!strcmp(a, "--key")) {
            key = (uint32_t)strtoul(v, NULL, 0);
        } else if (!strcmp(a, "--domain")) {
            domain = (uint16_t)atoi(v);
        } else if (!strcmp(a, "--ns")) {
            g_ns = *v ? v : NULL;
        } else if (!strcmp(a, "--synct")) {
            g_synct = atoi(v) != 0;
        } else if (!strcmp(a, "--localhost-only")) {
            localhost_only = atoi(v) != 0;
        } else if (!strcmp(a, "--duration")) {
            duration_s = atof(v);
        } else if (!strcmp(a, "--deny")) {
            if (strcmp(v, "arm") && strcmp(v, "offboard") && strcmp(v, "hold") && strcmp(v, "land")) {
                fprintf(stderr, "px4like: --deny takes arm, offboard, hold or land, not '%s'\n", v);
                return 2;
            }
            g_deny = v;
        } else if (!strcmp(a, "--odometry-stop-after-arm")) {
            odometry_stop_s = atof(v);
        } else {
            usage();
            return 2;
        }
        i++;
    }
    if (key == 0) {
        fprintf(stderr, "px4like: session key must be different from zero\n");
        return 2;
    }
    g_mono_start_ns = mono_ns();
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);

    uxrUDPTransport transport;
    if (!uxr_init_udp_transport(&transport, UXR_IPv4, ip, port)) {
        fprintf(stderr, "px4like: uxr_init_udp_transport failed\n");
        return 1;
    }
    bool pong = false;
    for (int i = 0; i < 20 && !pong && !g_stop; i++) {
        pong = uxr_ping_agent_attempts(&transport.comm, 500, 1);
    }
    if (!pong) {
        fprintf(stderr, "px4like: no agent at %s:%s\n", ip, port);
        return 1;
    }
    uxr_init_session(&g_session, &transport.comm, key);
    if (!uxr_create_session(&g_session)) {
        fprintf(stderr, "px4like: uxr_create_session failed\n");
        return 1;
    }
    static uint8_t reliable_out_buf[BUFFER_SIZE], best_effort_out_buf[2048], reliable_in_buf[BUFFER_SIZE];
    g_reliable_out = uxr_create_output_reliable_stream(&g_session, reliable_out_buf,
                                                       sizeof(reliable_out_buf), STREAM_HISTORY);
    g_best_effort_out = uxr_create_output_best_effort_stream(&g_session, best_effort_out_buf,
                                                             sizeof(best_effort_out_buf));
    (void)uxr_create_input_reliable_stream(&g_session, reliable_in_buf, sizeof(reliable_in_buf),
                                           STREAM_HISTORY);
    g_best_effort_in = uxr_create_input_best_effort_stream(&g_session);

    /* participant by XML, as PX4 builds it */
    char xml[768];
    const char *ns = g_ns ? g_ns : "";
    if (localhost_only) {
        snprintf(xml, sizeof(xml),
                 "<dds><profiles><transport_descriptors><transport_descriptor>"
                 "<transport_id>udp_localhost</transport_id><type>UDPv4</type>"
                 "<interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>"
                 "</transport_descriptor></transport_descriptors></profiles>"
                 "<participant><rtps><name>%s/px4_micro_xrce_dds</name>"
                 "<useBuiltinTransports>false</useBuiltinTransports>"
                 "<userTransports><transport_id>udp_localhost</transport_id></userTransports>"
                 "</rtps></participant></dds>", ns);
    } else {
        snprintf(xml, sizeof(xml),
                 "<dds><participant><rtps><name>%s/px4_micro_xrce_dds</name></rtps>"
                 "</participant></dds>", ns);
    }
    uxrObjectId participant = uxr_object_id(0x01, UXR_PARTICIPANT_ID);
    uint16_t preq = uxr_buffer_create_participant_xml(&g_session, g_reliable_out, participant,
                                                      domain, xml, UXR_REPLACE);
    if (!run_requests(&preq, 1, "participant")) {
        return 1;
    }
    uxr_set_topic_callback(&g_session, on_topic, NULL);
    for (uint16_t i = 0; i < N_IN; i++) {
        if (!create_reader(participant, i, &g_in[i])) {
            return 1;
        }
    }
    uxr_set_time_callback(&g_session, on_time, NULL);
    if (g_synct) {
        while (!g_stop && !uxr_sync_session(&g_session, 1000)) {
        }
    }
    for (uint16_t i = 0; i < N_OUT; i++) {
        if (!create_writer(participant, (uint16_t)(i + 1), &g_out[i])) {
            return 1;
        }
    }

    memset(&g_status, 0, sizeof(g_status));
    g_status.arming_state = ARMING_STATE_DISARMED;
    g_status.nav_state = NAV_POSCTL;
    g_status.nav_state_user_intention = NAV_POSCTL;
    g_status.valid_nav_states_mask = 0x0027401Fu;
    g_status.can_set_nav_states_mask = 0x0007401Fu;
    g_status.hil_state = 0;
    g_status.vehicle_type = 1;  /* VEHICLE_TYPE_ROTARY_WING */
    g_status.system_type = 14;  /* MAV_TYPE_OCTOROTOR */
    g_status.system_id = 1;
    g_status.component_id = 1;
    g_status.power_input_valid = true;
    g_status.pre_flight_checks_pass = true;
    g_status.gcs_connection_lost_counter = 3;

    printf("{\"ev\":\"ready\",\"hrt_us\":%" PRIu64 ",\"epoch_us\":%" PRId64
           ",\"time_offset_us\":%" PRId64 ",\"synct\":%s,\"odometry_sample_age_us\":%d}\n",
           hrt_absolute_time(), epoch_us(), g_time_offset_us, g_synct ? "true" : "false",
           ODOMETRY_SAMPLE_AGE_US);
    fflush(stdout);

    uint64_t t_end = hrt_absolute_time() + (uint64_t)(duration_s * 1e6);
    uint64_t next_odometry = 0, next_status = 0, next_sync = hrt_absolute_time() + 1000000;
    bool odometry_stopped = false;
    while (!g_stop && hrt_absolute_time() < t_end) {
        uint64_t now = hrt_absolute_time();
        bool odometry_on = odometry_stop_s < 0 || g_status.arming_state != ARMING_STATE_ARMED
                           || now - g_status.armed_time < (uint64_t)(odometry_stop_s * 1e6);
        if (!odometry_on && !odometry_stopped) {
            odometry_stopped = true;
            printf("{\"ev\":\"odometry_stopped\",\"hrt_us\":%" PRIu64 "}\n", now);
        }
        if (odometry_on && now >= next_odometry) {
            next_odometry = next_odometry + 10000 > now ? next_odometry + 10000 : now + 10000;
            /* 100 Hz, without drift */
            VehicleOdometry o = ODOMETRY_TEMPLATE;
            o.timestamp = now;
            o.timestamp_sample = now - ODOMETRY_SAMPLE_AGE_US;
            Buf w = {.n = 0, .ok = true};
            ser_odometry(&w, &o);
            publish(&g_out[OUT_ODOMETRY], &w);
            if (g_out[OUT_ODOMETRY].count <= 3) {
                printf("{\"ev\":\"tx\",\"topic\":\"vehicle_odometry\",\"len\":%zu,\"timestamp\":%"
                       PRIu64 ",\"wire_timestamp\":%" PRIu64 ",\"epoch_us\":%" PRId64 "}\n",
                       w.n, o.timestamp, o.timestamp + (uint64_t)g_time_offset_us, epoch_us());
            }
        }
        if (now >= next_status) {
            next_status = next_status + 200000 > now ? next_status + 200000 : now + 200000;
            /* 5 Hz */
            g_status.timestamp = now;
            Buf w = {.n = 0, .ok = true};
            ser_status(&w, &g_status);
            publish(&g_out[OUT_STATUS], &w);
        }
        if (g_synct && now >= next_sync) {
            next_sync = now + 1000000;
            uxr_sync_session(&g_session, 100);
        }
        uxr_run_session_timeout(&g_session, 1);
        fflush(stdout);
    }
    printf("{\"ev\":\"summary\",\"tx\":{");
    for (size_t i = 0; i < N_OUT; i++) {
        printf(i ? ",\"%s\":%" PRIu32 : "\"%s\":%" PRIu32, g_out[i].name, g_out[i].count);
    }
    printf("},\"rx\":{");
    for (size_t i = 0; i < N_IN; i++) {
        printf(i ? ",\"%s\":%" PRIu32 : "\"%s\":%" PRIu32, g_in[i].name, g_in[i].count);
    }
    printf("},\"syncs\":%" PRIu32 ",\"time_offset_us\":%" PRId64 "}\n", g_syncs, g_time_offset_us);
    fflush(stdout);
    uxr_delete_session_retries(&g_session, 1);
    uxr_close_udp_transport(&transport);
    return 0;
}
