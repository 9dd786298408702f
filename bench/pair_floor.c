/* The pair loop of a settled bed at the floor of compiled code: tdem's contact arithmetic
 * (Hertz-Mindlin, tangential history rotated onto the tangent plane with its length kept,
 * Coulomb cap, LIGGGHTS' damping) over a half neighbour list, one pass, each pair's force added
 * to both particles at once (Newton's third law, as LAMMPS' gran/hertz/history does), in plain C.
 * Not tdem: bench/compare_liggghts.py (--peers pair-floor) writes the bed and the list, compiles this
 * with gcc -O2 and reads the timing it prints.
 *
 * usage: pair_floor BED_FILE STEPS   (BED_FILE: see compare_liggghts.py: write_pair_floor)
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct { double x, y, z; } vec;

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: %s BED_FILE STEPS\n", argv[0]); return 2; }
    FILE *in = fopen(argv[1], "rb");
    if (!in) { perror(argv[1]); return 1; }
    int32_t n, n_pairs;
    /* per pair of kinds (one kind here): R* (m), k_n factor (4/3 E*), k_t factor (8 G*),
       normal and tangential damping factors, friction; the time step (s) */
    double effective_radius, normal_stiffness, tangential_stiffness, normal_damping, tangential_damping, friction,
        time_step, radius_value;
    if (fread(&n, 4, 1, in) != 1 || fread(&n_pairs, 4, 1, in) != 1) return 1;
    double header[8];
    if (fread(header, 8, 8, in) != 8) return 1;
    effective_radius = header[0]; normal_stiffness = header[1]; tangential_stiffness = header[2];
    normal_damping = header[3]; tangential_damping = header[4]; friction = header[5]; time_step = header[6];
    radius_value = header[7];
    vec *position = malloc(n * sizeof(vec)), *velocity = calloc(n, sizeof(vec)), *spin = calloc(n, sizeof(vec));
    vec *force = calloc(n, sizeof(vec)), *torque = calloc(n, sizeof(vec));
    double *radius = malloc(n * sizeof(double));
    int32_t *first = malloc((n + 1) * sizeof(int32_t)), *neighbour = malloc(n_pairs * sizeof(int32_t));
    vec *history = calloc(n_pairs, sizeof(vec));
    if (fread(position, sizeof(vec), n, in) != (size_t)n || fread(first, 4, n + 1, in) != (size_t)n + 1
        || fread(neighbour, 4, n_pairs, in) != (size_t)n_pairs) return 1;
    fclose(in);
    for (int i = 0; i < n; i++) radius[i] = radius_value;
    int steps = atoi(argv[2]);
    long contacts = 0;
    double started = now();
    for (int step = 0; step < steps; step++) {
        memset(force, 0, n * sizeof(vec));
        memset(torque, 0, n * sizeof(vec));
        for (int i = 0; i < n; i++) {
            vec pi = position[i], vi = velocity[i], wi = spin[i];
            double ri = radius[i];
            vec fi = {0, 0, 0}, ti = {0, 0, 0};
            for (int e = first[i]; e < first[i + 1]; e++) {
                int j = neighbour[e];
                double dx = pi.x - position[j].x, dy = pi.y - position[j].y, dz = pi.z - position[j].z;
                double radius_sum = ri + radius[j];
                double r2 = dx * dx + dy * dy + dz * dz;
                if (r2 >= radius_sum * radius_sum) {
                    history[e].x = history[e].y = history[e].z = 0.0;
                    continue;
                }
                contacts++;
                double r = sqrt(r2), inv = 1.0 / r;
                double nx = dx * inv, ny = dy * inv, nz = dz * inv;
                double overlap = radius_sum - r;
                double li = ri - 0.5 * overlap, lj = radius[j] - 0.5 * overlap;
                vec wj = spin[j];
                double vx = vi.x - velocity[j].x, vy = vi.y - velocity[j].y, vz = vi.z - velocity[j].z;
                double vn = vx * nx + vy * ny + vz * nz;
                double sx = li * wi.x + lj * wj.x, sy = li * wi.y + lj * wj.y, sz = li * wi.z + lj * wj.z;
                double tx = vx - vn * nx + (ny * sz - nz * sy);
                double ty = vy - vn * ny + (nz * sx - nx * sz);
                double tz = vz - vn * nz + (nx * sy - ny * sx);
                double stiffness_factor = sqrt(effective_radius * overlap), damping_factor = sqrt(stiffness_factor);
                double kn = normal_stiffness * stiffness_factor;
                double fn = kn * overlap - normal_damping * damping_factor * vn;
                double kt = tangential_stiffness * stiffness_factor;
                vec d = history[e];
                double length2 = d.x * d.x + d.y * d.y + d.z * d.z;
                double dn = d.x * nx + d.y * ny + d.z * nz;
                d.x -= dn * nx; d.y -= dn * ny; d.z -= dn * nz;
                double projected2 = d.x * d.x + d.y * d.y + d.z * d.z;
                if (projected2 > 0.0) {
                    double scale = sqrt(length2 / projected2);
                    d.x *= scale; d.y *= scale; d.z *= scale;
                }
                d.x += tx * time_step; d.y += ty * time_step; d.z += tz * time_step;
                double ftx = -kt * d.x, fty = -kt * d.y, ftz = -kt * d.z;
                double spring2 = kt * kt * (d.x * d.x + d.y * d.y + d.z * d.z);
                double limit = friction * fabs(fn);
                if (spring2 > limit * limit) {
                    double cap = limit / sqrt(spring2);
                    ftx *= cap; fty *= cap; ftz *= cap;
                    d.x *= cap; d.y *= cap; d.z *= cap;
                } else {
                    ftx -= tangential_damping * damping_factor * tx;
                    fty -= tangential_damping * damping_factor * ty;
                    ftz -= tangential_damping * damping_factor * tz;
                }
                history[e] = d;
                double fx = fn * nx + ftx, fy = fn * ny + fty, fz = fn * nz + ftz;
                double cx = ny * ftz - nz * fty, cy = nz * ftx - nx * ftz, cz = nx * fty - ny * ftx;
                fi.x += fx; fi.y += fy; fi.z += fz;
                ti.x -= li * cx; ti.y -= li * cy; ti.z -= li * cz;
                force[j].x -= fx; force[j].y -= fy; force[j].z -= fz;
                torque[j].x -= lj * cx; torque[j].y -= lj * cy; torque[j].z -= lj * cz;
            }
            force[i].x += fi.x; force[i].y += fi.y; force[i].z += fi.z;
            torque[i].x += ti.x; torque[i].y += ti.y; torque[i].z += ti.z;
        }
    }
    double seconds = now() - started;
    double check = 0;
    for (int i = 0; i < n; i++) check += force[i].z;
    printf("%d particles, %d pairs listed, %.3f contacts a particle, %d steps: %.6f s, %.2f ns per particle-step "
           "(sum of Fz %.6e N)\n", n, n_pairs, 2.0 * contacts / ((double)n * steps), steps, seconds,
           1e9 * seconds / ((double)n * steps), check);
    return 0;
}
