/* One update of the paper's GAN for K seeds, as oneshot.fast.gan.update computes it.
 *
 * oneshot/fast/native.py builds this file once per network shape, with the
 * sizes as constants (-D below), so that every loop has a known length and
 * the compiler keeps a row of a layer in vector registers.  The arithmetic is
 * the one of oneshot.fast.gan.update, in another order and with another
 * tanh, so the two agree within tolerances (tests/test_native.py), not bit
 * for bit.
 *
 * Constants: OBS (state numbers), ACT (G's outputs), AIN (the action numbers
 * D reads), HIDDEN (the hidden widths, comma-separated), NH (how many),
 * DISCRETE (0 or 1), INPUT (0 softmax, 1 straight-through, 2 Gumbel) and
 * SATURATING (G's loss: 1 saturating, 0 non-saturating), MAXW, the widest layer, and
 * Adam's BETA1, BETA2 and EPS.
 *
 * Layout, as oneshot.fast.batched.Stack: row k of g (K x PG) and d (K x PD)
 * holds layer after layer its weight (fan_in x fan_out, row-major) and its bias.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define NL (NH + 1)
static const int HS[NH] = {HIDDEN};
#define DIN (OBS + AIN)
#define GW(l) ((l) == 0 ? OBS : HS[(l) - 1])  /* layer l's fan-in in G */
#define GO(l) ((l) == NH ? ACT : HS[(l)])     /* and its fan-out */
#define DW(l) ((l) == 0 ? DIN : HS[(l) - 1])
#define DO(l) ((l) == NH ? 1 : HS[(l)])

static int count(int discriminator) {
    int total = 0;
    for (long l = 0; l < NL; l++) {
        int in = discriminator ? DW(l) : GW(l), out = discriminator ? DO(l) : GO(l);
        total += in * out + out;
    }
    return total;
}

/* e^x for x in float32's range, to about 1e-7 relative: e^x = 2^n e^r with
 * |r| <= ln 2 / 2, e^r by its Taylor series to r^7 (error below 6e-9).  Written
 * out, unlike libm's expf, it becomes vector instructions in a loop. */
static inline float exp_approx(float x) {
    x = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);  /* fminf, fmaxf: calls, not vectors */
    float n = floorf(x * 1.44269504f + 0.5f);
    float r = x - n * 0.693145752f - n * 1.42860677e-6f;  /* ln 2 in two parts */
    float p = 1.0f / 5040.0f;
    p = p * r + 1.0f / 720.0f;
    p = p * r + 1.0f / 120.0f;
    p = p * r + 1.0f / 24.0f;
    p = p * r + 1.0f / 6.0f;
    p = p * r + 0.5f;
    p = p * r + 1.0f;
    p = p * r + 1.0f;
    int32_t bits = ((int32_t)n + 127) << 23;
    float scale;
    memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}

/* tanh x = 2 / (1 + e^(-2x)) - 1, as oneshot.fast.batched.tanh: within about 3e-7. */
static inline float tanh_approx(float x) {
    return 2.0f / (1.0f + exp_approx(-2.0f * x)) - 1.0f;
}

static inline float sigmoid(float x) { return 1.0f / (1.0f + exp_approx(-x)); }

/* log(1 + t) for t in [0, 1]: 2 atanh(s) with s = t / (2 + t) <= 1/3, by its series
 * 2 (s + s^3/3 + ... + s^13/13); the first term left out is below 2e-8 of the sum. */
static inline float log1p_small(float t) {
    float s = t / (2.0f + t), s2 = s * s;
    float p = 1.0f / 13.0f;
    p = p * s2 + 1.0f / 11.0f;
    p = p * s2 + 1.0f / 9.0f;
    p = p * s2 + 1.0f / 7.0f;
    p = p * s2 + 1.0f / 5.0f;
    p = p * s2 + 1.0f / 3.0f;
    p = p * s2 + 1.0f;
    return 2.0f * s * p;
}

/* log(1 + e^x) = max(x, 0) + log(1 + e^-|x|), as torch's softplus; the loss records'. */
static inline float softplus(float x) {
    return (x > 0.0f ? x : 0.0f) + log1p_small(exp_approx(x > 0.0f ? -x : x));
}

/* Inlined at each call, so that its sizes are the call's constants. */
#define INLINE static inline __attribute__((always_inline))

/* A vector of V floats: GCC's vector extension, lowered to the machine's own
 * registers (one AVX-512 register, two AVX2 ones, four SSE ones). */
#define V 16
typedef float vf __attribute__((vector_size(4 * V), aligned(4), may_alias));
#define LOAD(p) (*(const vf *)(p))
#define STORE(p, x) (*(vf *)(p) = (x))
/* Rows (or fan-ins) of a product taken together: four sums in flight, each in a
 * register, so that a weight row is loaded once for four rows. */
#define BLOCK 4
#define UNROLL _Pragma("GCC unroll 4")
#define LAYERS _Pragma("GCC unroll 8")

static inline float hsum(vf x) {
    float total = 0.0f;
    for (long i = 0; i < V; i++) total += x[i];
    return total;
}

/* The sum of n numbers, V at a time. */
static float total(int n, const float *x) {
    vf acc = {0};
    long i = 0;
    for (; i + V <= n; i += V) acc += LOAD(x + i);
    float sum = hsum(acc);
    for (; i < n; i++) sum += x[i];
    return sum;
}

/* y (R x C) = x (R x I) W (I x C) + b (none if b is NULL), V columns at a
 * time; the columns past the last multiple of V, one at a time. */
INLINE void product(long R, long I, long C, const float *x, const float *W,
                    const float *b, float *y) {
    long c = 0;
    for (; c + V <= C; c += V) {
        vf bias = b ? LOAD(b + c) : (vf){0};
        long r = 0;
        for (; r + BLOCK <= R; r += BLOCK) {
            vf acc[BLOCK];
            UNROLL for (long j = 0; j < BLOCK; j++) acc[j] = bias;
            for (long i = 0; i < I; i++) {
                vf w = LOAD(W + i * C + c);
                UNROLL for (long j = 0; j < BLOCK; j++)
                    acc[j] += x[(r + j) * I + i] * w;
            }
            UNROLL for (long j = 0; j < BLOCK; j++)
                STORE(y + (r + j) * C + c, acc[j]);
        }
        for (; r < R; r++) {
            vf acc = bias;
            for (long i = 0; i < I; i++)
                acc += x[r * I + i] * LOAD(W + i * C + c);
            STORE(y + r * C + c, acc);
        }
    }
    for (; c < C; c++)
        for (long r = 0; r < R; r++) {
            float acc = b ? b[c] : 0.0f;
            for (long i = 0; i < I; i++) acc += x[r * I + i] * W[i * C + c];
            y[r * C + c] = acc;
        }
}

/* y (R x C) = x (R x I) Wt^T + b, Wt (C x I) holding a row per output: for narrow
 * outputs (D's logit, G's actions, G's action gradient), V inputs at a time. */
INLINE void narrow(long R, long I, long C, const float *x, const float *Wt, const float *b,
                   float *y) {
    for (long r = 0; r < R; r++)
        for (long c = 0; c < C; c++) {
            vf acc = {0};
            long i = 0;
            for (; i + V <= I; i += V) acc += LOAD(x + r * I + i) * LOAD(Wt + c * I + i);
            float total = hsum(acc) + (b ? b[c] : 0.0f);
            for (; i < I; i++) total += x[r * I + i] * Wt[c * I + i];
            y[r * C + c] = total;
        }
}

/* A layer's output, x W + b, by whichever of the two suits its width. */
INLINE void dense(long R, long I, long C, const float *x, const float *W, const float *b,
                  float *y, float *Wt, int squash) {
    if (C >= V) {
        product(R, I, C, x, W, b, y);
    } else {
        for (long i = 0; i < I; i++)
            for (long c = 0; c < C; c++) Wt[c * I + i] = W[i * C + c];
        narrow(R, I, C, x, Wt, b, y);
    }
    if (squash)
        for (long n = 0; n < R * C; n++) y[n] = tanh_approx(y[n]);
}

/* gW (I x C) = h^T dz and gb (C) = the sum of dz's rows: h (R x I), dz (R x C). */
INLINE void weight_grad(long R, long I, long C, const float *h, const float *dz, float *gW,
                        float *gb) {
    long c = 0;
    for (; c + V <= C; c += V) {  /* wide: V columns of BLOCK rows of gW at a time */
        vf sum = {0};
        for (long r = 0; r < R; r++) sum += LOAD(dz + r * C + c);
        STORE(gb + c, sum);
        long i = 0;
        for (; i + BLOCK <= I; i += BLOCK) {
            vf acc[BLOCK];
            UNROLL for (long j = 0; j < BLOCK; j++) acc[j] = (vf){0};
            for (long r = 0; r < R; r++) {
                vf z = LOAD(dz + r * C + c);
                UNROLL for (long j = 0; j < BLOCK; j++) acc[j] += h[r * I + i + j] * z;
            }
            UNROLL for (long j = 0; j < BLOCK; j++) STORE(gW + (i + j) * C + c, acc[j]);
        }
        for (; i < I; i++) {
            vf acc = {0};
            for (long r = 0; r < R; r++) acc += h[r * I + i] * LOAD(dz + r * C + c);
            STORE(gW + i * C + c, acc);
        }
    }
    for (; c < C; c++) {          /* narrow: V fan-ins of one column at a time */
        gb[c] = 0.0f;
        for (long r = 0; r < R; r++) gb[c] += dz[r * C + c];
        long i = 0;
        for (; i + V <= I; i += V) {
            vf acc = {0};
            for (long r = 0; r < R; r++) acc += LOAD(h + r * I + i) * dz[r * C + c];
            for (long j = 0; j < V; j++) gW[(i + j) * C + c] = acc[j];
        }
        for (; i < I; i++) {
            float acc = 0.0f;
            for (long r = 0; r < R; r++) acc += h[r * I + i] * dz[r * C + c];
            gW[i * C + c] = acc;
        }
    }
}

/* dz_in (R x I) = (dz (R x C) W^T) (1 - h^2): back through layer W (I x C) and
 * the tanh whose outputs h (R x I) were its input; Wt is room for W^T. */
INLINE void back_through(long R, long I, long C, const float *dz, const float *W,
                         const float *h, float *dz_in, float *Wt) {
    if (I >= V) {
        for (long i = 0; i < I; i++)
            for (long c = 0; c < C; c++) Wt[c * I + i] = W[i * C + c];
        product(R, C, I, dz, Wt, NULL, dz_in);
    } else {
        narrow(R, C, I, dz, W, NULL, dz_in);  /* W's rows are W^T's columns */
    }
    for (long n = 0; n < R * I; n++) dz_in[n] *= 1.0f - h[n] * h[n];
}

/* One step of Adam, as torch.optim.Adam and oneshot.fast.batched.adam take it; its
 * constants (BETA1, BETA2, EPS: -D, from oneshot.fast.batched) are rounded to float
 * from double, as torch's Python numbers are when they meet float32 weights. */
static void adam(int P, float *p, const float *g, float *m, float *v, float step, float root) {
    const float rate1 = (float)(1.0 - BETA1), beta2 = (float)BETA2;
    const float rate2 = (float)(1.0 - BETA2), eps = (float)EPS;
    for (long i = 0; i < P; i++) {
        m[i] = m[i] + rate1 * (g[i] - m[i]);
        v[i] = v[i] * beta2 + rate2 * (g[i] * g[i]);
        p[i] = p[i] - step * m[i] / (sqrtf(v[i]) / root + eps);
    }
}

/* Floats of room one update needs for batches of up to B rows. */
int64_t gan_update_room(int64_t B) {
    int64_t w = MAXW, room = 0;
    room += B * (OBS + 2 * AIN + ACT);  /* s, the expert's and G's actions, saved */
    for (long l = 1; l <= NL; l++) room += B * GO(l - 1);  /* G's outputs */
    room += 2 * B * DIN;                              /* D's inputs */
    for (long l = 1; l <= NL; l++) room += 2 * B * DO(l - 1);  /* D's outputs */
    room += 2 * 2 * B * w;                            /* two gradients in flight */
    room += count(0) + count(1) + (w * w > B * AIN ? w * w : B * AIN);  /* gradients, a W^T */
    return room;
}

int64_t gan_parameters(int64_t discriminator) { return count((int)discriminator); }

/* The update's tanh on n numbers, for tests/test_native.py to hold to torch.tanh. */
void gan_tanh(int64_t n, const float *x, float *y) {
    for (int64_t i = 0; i < n; i++) y[i] = tanh_approx(x[i]);
}

/* The layers of one network's row: W_l and b_l pointers. */
static void views(float *row, int discriminator, float **W, float **b) {
    for (long l = 0; l < NL; l++) {
        int in = discriminator ? DW(l) : GW(l), out = discriminator ? DO(l) : GO(l);
        W[l] = row;
        b[l] = row + in * out;
        row += in * out + out;
    }
}

/* The update for every seed k < K, in place: g, d and their Adam moments (2 x K x P)
 * become the new ones, and totals (4 x K) gains this update's D loss, G loss, mean
 * D on the expert's pairs and on G's.  states (N x OBS), expert (N x AIN), t (K x B)
 * the timesteps of each seed's batch, uniform (K x B x ACT) its Gumbel noise (read
 * only when INPUT is 2), correction this step's (step size, sqrt of the second
 * moment's bias correction), room gan_update_room(B) floats. */
void gan_update(int64_t K, int64_t B, const float *states, const float *expert, float *g,
                float *d, float *g_moments, float *d_moments, const float *correction,
                float *totals, const int64_t *t, const float *uniform, float *room) {
    const long PG = count(0), PD = count(1), R = B, W2 = MAXW;
    float *s = room, *ae = s + R * OBS, *ag = ae + R * AIN, *saved = ag + R * AIN;
    float *gout[NL + 1], *dout[NL + 1];
    float *next = saved + R * ACT;
    gout[0] = s;
    for (long l = 1; l <= NL; l++) { gout[l] = next; next += R * GO(l - 1); }
    dout[0] = next; next += 2 * R * DIN;
    for (long l = 1; l <= NL; l++) { dout[l] = next; next += 2 * R * DO(l - 1); }
    float *dz = next, *dz2 = dz + 2 * R * W2, *ggrad = dz2 + 2 * R * W2, *dgrad = ggrad + PG;
    float *wt = dgrad + PD;

    for (int64_t k = 0; k < K; k++) {
        float *gk = g + k * PG, *dk = d + k * PD, *GWs[NL], *Gb[NL], *DWs[NL], *Db[NL];
        views(gk, 0, GWs, Gb);
        views(dk, 1, DWs, Db);
        for (long r = 0; r < R; r++) {
            int64_t row = t[k * B + r];
            memcpy(s + r * OBS, states + row * OBS, OBS * sizeof(float));
            memcpy(ae + r * AIN, expert + row * AIN, AIN * sizeof(float));
        }
        /* G's actions: tanh for a Box, or the softmax's probabilities (softmax) or
         * the one-hot of their argmax (straight-through, Gumbel) */
        LAYERS for (long l = 0; l < NL; l++)
            dense(R, GW(l), GO(l), gout[l], GWs[l], Gb[l], gout[l + 1], wt, l < NH);
        const float *raw = gout[NL];
        if (!DISCRETE)
            for (long n = 0; n < R * ACT; n++) saved[n] = ag[n] = tanh_approx(raw[n]);
        for (long r = 0; DISCRETE && r < R; r++) {
            float logits[ACT], top = -INFINITY, sum = 0.0f;
            int best = 0;
            for (long a = 0; a < ACT; a++) {
                logits[a] = raw[r * ACT + a];
                if (INPUT == 2) {
                    float u = fmaxf(uniform[(k * B + r) * ACT + a], 1e-10f);
                    logits[a] -= logf(-logf(u));
                }
                top = fmaxf(top, logits[a]);
            }
            for (long a = 0; a < ACT; a++) sum += (logits[a] = exp_approx(logits[a] - top));
            for (long a = 0; a < ACT; a++) {
                float p = logits[a] / sum;
                saved[r * ACT + a] = p;
                if (p > saved[r * ACT + best]) best = a;
            }
            for (long a = 0; a < ACT; a++)
                ag[r * AIN + a] = INPUT == 0 ? saved[r * ACT + a] : (float)(a == best);
        }

        /* D's step, eq. 4.3, on the expert's pairs (rows 0..B-1) and G's (B..2B-1) */
        for (long r = 0; r < R; r++) {
            memcpy(dout[0] + r * DIN, s + r * OBS, OBS * sizeof(float));
            memcpy(dout[0] + r * DIN + OBS, ae + r * AIN, AIN * sizeof(float));
            memcpy(dout[0] + (R + r) * DIN, s + r * OBS, OBS * sizeof(float));
            memcpy(dout[0] + (R + r) * DIN + OBS, ag + r * AIN, AIN * sizeof(float));
        }
        LAYERS for (long l = 0; l < NL; l++)
            dense(2 * R, DW(l), DO(l), dout[l], DWs[l], Db[l], dout[l + 1], wt, l < NH);
        float *terms = dz2;  /* each row's loss and D, summed after: a loop without sums
                                is a loop of vector instructions */
        for (long r = 0; r < R; r++) {
            float e = dout[NL][r], q = dout[NL][R + r];
            terms[r] = softplus(-e) + softplus(q);
            terms[R + r] = sigmoid(e);
            terms[2 * R + r] = sigmoid(q);
            dz[r] = -sigmoid(-e) / (float)R;
            dz[R + r] = sigmoid(q) / (float)R;
        }
        float d_loss = total(R, terms), d_expert = total(R, terms + R);
        float d_generated = total(R, terms + 2 * R);
        float *grad = dz, *spare = dz2, *dgW[NL], *dgb[NL];
        views(dgrad, 1, dgW, dgb);  /* the gradient laid out as the weights are */
        LAYERS for (long l = NL - 1; l >= 0; l--) {   /* D's gradient, last layer first */
            weight_grad(2 * R, DW(l), DO(l), dout[l], grad, dgW[l], dgb[l]);
            if (l > 0) {
                back_through(2 * R, DW(l), DO(l), grad, DWs[l], dout[l], spare, wt);
                float *swap = grad; grad = spare; spare = swap;
            }
        }
        adam(PD, dk, dgrad, d_moments + k * PD, d_moments + (K + k) * PD, correction[0],
             correction[1]);

        /* G's step, eq. 4.6, through the updated D to its action input */
        LAYERS for (long l = 0; l < NL; l++)
            dense(R, DW(l), DO(l), dout[l] + (l == 0 ? R * DIN : 0), DWs[l], Db[l],
                  dout[l + 1], wt, l < NH);
        for (long r = 0; r < R; r++) {
            float z = dout[NL][r];
            terms[r] = SATURATING ? -softplus(z) : softplus(-z);
            dz[r] = -sigmoid(SATURATING ? z : -z) / (float)R;
        }
        float g_loss = total(R, terms);
        grad = dz, spare = dz2;
        LAYERS for (long l = NL - 1; l > 0; l--) {
            back_through(R, DW(l), DO(l), grad, DWs[l], dout[l], spare, wt);
            float *swap = grad; grad = spare; spare = swap;
        }
        /* d loss / d G's raw output: D's first layer's action rows, then the squash */
        float *graw = spare, *ga_all = wt;  /* rows OBS.. of D's first weight: W^T's columns */
        narrow(R, DO(0), AIN, grad, DWs[0] + OBS * DO(0), NULL, ga_all);
        for (long r = 0; r < R; r++) {
            const float *ga = ga_all + r * AIN;
            if (!DISCRETE) {
                for (long a = 0; a < ACT; a++) {
                    float y = saved[r * ACT + a];
                    graw[r * ACT + a] = ga[a] * (1.0f - y * y);
                }
            } else {
                float dot = 0.0f;
                for (long a = 0; a < ACT; a++) dot += ga[a] * saved[r * ACT + a];
                for (long a = 0; a < ACT; a++)
                    graw[r * ACT + a] = saved[r * ACT + a] * (ga[a] - dot);
            }
        }
        grad = graw, spare = graw == dz ? dz2 : dz;
        float *ggW[NL], *ggb[NL];
        views(ggrad, 0, ggW, ggb);
        LAYERS for (long l = NL - 1; l >= 0; l--) {   /* G's gradient */
            weight_grad(R, GW(l), GO(l), gout[l], grad, ggW[l], ggb[l]);
            if (l > 0) {
                back_through(R, GW(l), GO(l), grad, GWs[l], gout[l], spare, wt);
                float *swap = grad; grad = spare; spare = swap;
            }
        }
        adam(PG, gk, ggrad, g_moments + k * PG, g_moments + (K + k) * PG, correction[0],
             correction[1]);
        totals[k] += d_loss / (float)R;
        totals[K + k] += g_loss / (float)R;
        totals[2 * K + k] += d_expert / (float)R;
        totals[3 * K + k] += d_generated / (float)R;
    }
}
