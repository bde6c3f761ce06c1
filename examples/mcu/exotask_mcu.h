/* exotask on a microcontroller: what runs around a model exported with `exotask export --out model.tflite
 * --quantize int8`, in portable C99 (no allocation, no libc beyond math.h), for TensorFlow Lite Micro.
 *
 *   #include "model.h"        // written beside model.tflite by exotask export: the model and its constants
 *   #include "exotask_mcu.h"
 *
 *   static exotask_stream s;  exotask_init(&s);
 *   each IMU sample (acc m/s^2 or the sensor's units, gyro; the sensor's own axes):
 *     exotask_push(&s, sample);                                   // frame, NaN hold, ring buffer
 *     if (exotask_ready(&s)) {
 *         exotask_prepare(&s, input_tensor->data.int8);           // resampling (banded), min-max, int8
 *         interpreter.Invoke();
 *         float phase = exotask_angle(output0->data.int8, 0);     // gait phase in % [0, 100)
 *         int terrain = exotask_argmax(output1->data.int8, 1);    // index into exotask_classes_terrain
 *         if (exotask_window_ok(&s)) act(); else fall_back();
 *     }
 *
 * It follows exotask.stream.StreamPredictor sample for sample: the ring buffer holds each sample twice so the
 * newest window is one contiguous block; a non-finite value is replaced by the channel's last finite one and
 * the window is not ok while it lies inside; the window is resampled to the model's records by the export's
 * banded map (each record a weighted sum of a few consecutive samples), each channel min-max scaled to [0, 1]
 * (a constant channel gives zeros) and quantized with the input tensor's scale and zero point.
 * tests/unit/deploy/test_litert.py builds it on the host (host_check.c) and checks its input tensor against the
 * Python predictor's, every sample of a walk.
 */
#ifndef EXOTASK_MCU_H
#define EXOTASK_MCU_H

#include <math.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    float ring[2 * EXOTASK_WINDOW][6]; /* each sample twice: the window is ring[pos .. pos + WINDOW) */
    float last[6];                     /* each channel's last finite value */
    int32_t pos;                       /* where the next sample goes */
    int32_t seen;                      /* samples pushed (saturates at the window length) */
    int32_t since_bad;                 /* samples since the last non-finite one */
} exotask_stream;

static inline void exotask_init(exotask_stream *s) {
    memset(s, 0, sizeof *s);
    s->since_bad = EXOTASK_WINDOW;
}

/* one sample in the sensor's own axes and units: turned into the model's frame, then into the ring */
static inline void exotask_push(exotask_stream *s, const float raw[6]) {
    float x[6];
    int bad = 0, identity = 1;
    for (int i = 0; i < 9; i++) /* as the Python predictor: an identity frame is not multiplied (0 * NaN) */
        identity &= exotask_frame_acc[i] == (i % 4 == 0) && exotask_frame_gyro[i] == (i % 4 == 0);
    if (identity) memcpy(x, raw, sizeof x);
    else for (int m = 0; m < 2; m++) {
        const float *a = m ? exotask_frame_gyro : exotask_frame_acc;
        for (int r = 0; r < 3; r++)
            x[3 * m + r] = a[3 * r] * raw[3 * m] + a[3 * r + 1] * raw[3 * m + 1] + a[3 * r + 2] * raw[3 * m + 2];
    }
    for (int c = 0; c < 6; c++) {
        if (!isfinite(x[c])) {
            x[c] = s->last[c];
            bad = 1;
        }
        s->last[c] = x[c];
    }
    s->since_bad = bad ? 0 : (s->since_bad < EXOTASK_WINDOW ? s->since_bad + 1 : EXOTASK_WINDOW);
    memcpy(s->ring[s->pos], x, sizeof x);
    memcpy(s->ring[s->pos + EXOTASK_WINDOW], x, sizeof x);
    s->pos = (s->pos + 1) % EXOTASK_WINDOW;
    if (s->seen < EXOTASK_WINDOW) s->seen++;
}

/* a full window has arrived */
static inline int exotask_ready(const exotask_stream *s) { return s->seen >= EXOTASK_WINDOW; }

/* the window holds only finite samples (a controller falls back to a safe behaviour otherwise) */
static inline int exotask_window_ok(const exotask_stream *s) { return s->since_bad >= EXOTASK_WINDOW; }

/* the model's input (1, 6, LENGTH), int8, channels first, from the newest window; scale[12]: each channel's
 * minimum then maximum (for a head that reads the window's scale; pass NULL otherwise) */
static inline void exotask_prepare(const exotask_stream *s, int8_t *input, float *scale) {
    static float w[6][EXOTASK_LENGTH];
    const float (*window)[6] = (const float (*)[6])s->ring[s->pos];
    for (int r = 0; r < EXOTASK_LENGTH; r++) {
        const float *wt = exotask_band_weight[r];
        const float (*x)[6] = window + exotask_band_start[r];
        for (int c = 0; c < 6; c++) {
            float acc = 0.0f;
            for (int k = 0; k < EXOTASK_BAND; k++) acc += wt[k] * x[k][c];
            w[c][r] = acc;
        }
    }
    const float qs = exotask_input_scale[0];
    const int32_t zp = exotask_input_zero_point[0];
    for (int c = 0; c < 6; c++) {
        float lo = w[c][0], hi = w[c][0];
        for (int r = 1; r < EXOTASK_LENGTH; r++) {
            lo = w[c][r] < lo ? w[c][r] : lo;
            hi = w[c][r] > hi ? w[c][r] : hi;
        }
        if (scale) {
            scale[c] = lo;
            scale[6 + c] = hi;
        }
        const float range = hi - lo;
        const int flat = range <= EXOTASK_MINMAX_EPS * (fabsf(lo) > 1.0f ? fabsf(lo) : 1.0f);
        const float inv = flat ? 0.0f : 1.0f / range;
        for (int r = 0; r < EXOTASK_LENGTH; r++) {
            float q = rintf(((w[c][r] - lo) * inv) / qs) + (float)zp;
            input[c * EXOTASK_LENGTH + r] = (int8_t)(q < -128.0f ? -128 : q > 127.0f ? 127 : q);
        }
    }
}

static inline float exotask_dequantize(int8_t q, int task) {
    return ((float)q - (float)exotask_output_zero_point[task]) * exotask_output_scale[task];
}

/* an "angle" task's raw output (a unit vector) → its value in % of the cycle, [0, 100) */
static inline float exotask_angle(const int8_t *raw, int task) {
    const float two_pi = 6.283185307179586f;
    float theta = atan2f(exotask_dequantize(raw[1], task), exotask_dequantize(raw[0], task));
    float turns = fmodf(theta + two_pi, two_pi) / two_pi;
    return 100.0f * turns;
}

/* a "softmax" task's class: the largest raw output (int8 order is the dequantized order) */
static inline int exotask_argmax(const int8_t *raw, int task) {
    int best = 0;
    for (int k = 1; k < exotask_task_values[task]; k++)
        if (raw[k] > raw[best]) best = k;
    return best;
}

#endif /* EXOTASK_MCU_H */
