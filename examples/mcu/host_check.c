/* exotask_mcu.h on a PC: one sample per line on stdin (acc_x acc_y acc_z gyro_x gyro_y gyro_z), and for every
 * sample once a full window has arrived, one line on stdout: window_ok, then the model's int8 input tensor
 * (6 × EXOTASK_LENGTH, channels first). The suite compares it with the Python predictor's.
 *
 *   cc -std=c11 -O2 -I<folder of model.h> -include model.h examples/mcu/host_check.c -lm -o host_check
 */
#include <stdio.h>

#include "exotask_mcu.h"

int main(void) {
    static exotask_stream s;
    static int8_t input[6 * EXOTASK_LENGTH];
    exotask_init(&s);
    float x[6];
    while (scanf("%f %f %f %f %f %f", &x[0], &x[1], &x[2], &x[3], &x[4], &x[5]) == 6) {
        exotask_push(&s, x);
        if (!exotask_ready(&s)) continue;
        exotask_prepare(&s, input, NULL);
        printf("%d", exotask_window_ok(&s));
        for (int i = 0; i < 6 * EXOTASK_LENGTH; i++) printf(" %d", input[i]);
        printf("\n");
    }
    return 0;
}
