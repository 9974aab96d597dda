/* lpf.c: tables for the fluctuant-time low-pass filter (eq. 5.41), see lpf.h. */
#include "lpf.h"

#include <math.h>

void lpf_configure(lpf_table_t *t, float cutoff_rad_s, float step_s)
{
    float step = 1.0f;
    for (int k = 0; k < 4; k++) {
        for (int j = 0; j < 16; j++) {
            t->decay[k][j] = expf(-cutoff_rad_s * step_s * step * (float)j);
        }
        step *= 16.0f;
    }
}
