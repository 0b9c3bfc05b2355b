"""Index constants shared by the kernels and the Python side that fills their arrays.

Batched arrays carry the variant axis first ([V, ...]); the kernel's outermost loop runs over it.
"""

# veh_state [V, 4, 10]: rows of STATE_*, columns vehicle DOFs (m or rad, m/s or rad/s, ...)
# rail_state [V, 4, 2 * n_layers, NM]: rows of STATE_*, then (layer, q|r), then mode
# supp_state [V, 4, 2, Ns]: rows of STATE_*, then sleeper (0) | ballast (1), then sleeper index
STATE_X = 0      # displacement
STATE_V = 1      # velocity
STATE_A = 2      # acceleration at the current step
STATE_AP = 3     # acceleration at the previous step (Zhai's A_{n-1})
# Between kernel launches every state array holds A_n in STATE_A and A_{n-1} in STATE_AP. Inside a
# launch, the modal kernel's rail, supp and aug and the FE kernel's st let the two rows take turns
# (A_n is written over A_{n-2}, no copy; kernels.modal_vtcd.advance and kernels.assembled_vtcd.advance
# put them back at the launch's end).

# veh_par [V, 22, 10]: rows 0..9 stiffness matrix, 10..19 damping matrix, 20 1/mass, 21 gravity force
VP_K = 0
VP_C = 10
VP_INV_M = 20
VP_GRAV = 21
N_VP = 22

# rail_par [V, 5, n_layers, NM]: modal coefficients
RP_KQQ = 0   # 1/s^2
RP_KQR = 1   # 1/s^2
RP_KRR = 2   # 1/s^2
RP_CQ = 3    # 1/s
RP_MINV = 4  # 1 / generalised mass of q_k (Guyan-condensed modes carry their rotary inertia), -
N_RP = 5

# aug_state [V, 4, n_sets, Ns]: rows of STATE_*, static-correction set, sleeper column
# (workbench.model.rail_residual; mass-normalised, m kg^1/2). aug_par [V, N_AP, n_sets, Ns]:
AP_W2 = 0    # omega_c^2, 1/s^2
AP_C = 1     # 2 zeta omega_c, 1/s
AP_SL = 2    # a_c: displacement a_c T[i, c] u_c at sleeper i on the set's layer, 1/sqrt(kg)
N_AP = 3
# aug_tab [V, n_sets * n_layers * 2, Ns, TABLE_POINTS + 1]: row (set * n_layers + layer) * 2 + (0: A, 1: B),
# shapes sin(c' pi x/L) A(xi) + cos(c' pi x/L) B(xi) over one bay, 1/sqrt(kg)

# scal [V, N_SC]: per-variant scalars
SC_KP = 0        # pad stiffness, N/m
SC_CP = 1        # pad damping, N s/m
SC_MS_INV = 2    # 1 / sleeper mass, 1/kg (0 = sleeper fixed)
SC_KB = 3        # ballast stiffness, N/m
SC_CB = 4        # ballast damping, N s/m
SC_MB_INV = 5    # 1 / ballast mass, 1/kg (0 = ballast fixed)
SC_KSH = 6       # ballast shear stiffness, N/m
SC_CSH = 7       # ballast shear damping, N s/m
SC_KF = 8        # subgrade stiffness, N/m
SC_CF = 9        # subgrade damping, N s/m
SC_W_KHH = 10    # continuous web, modal: k/m_h, 1/s^2
SC_W_KHF = 11    # k/sqrt(m_h m_f), 1/s^2
SC_W_KFF = 12    # k/m_f, 1/s^2
SC_W_CHH = 13    # c/m_h, 1/s
SC_W_CHF = 14    # c/sqrt(m_h m_f), 1/s
SC_W_CFF = 15    # c/m_f, 1/s
SC_W_KD = 16     # discrete web spring per sleeper, N/m
SC_W_CD = 17     # discrete web damper per sleeper, N s/m
SC_NORM0 = 18    # mode normalisation sqrt(2/(m L)) of layer 0, 1/sqrt(kg)
SC_NORM1 = 19    # same, layer 1
SC_G = 20        # Hertz constant G, m/N^(2/3)
SC_SPEED = 21    # vehicle speed, m/s
SC_ETA_X0 = 22   # rail coordinate of the first rail-irregularity sample, m
SC_LS = 23       # sleeper spacing, m (bay of the static-correction tables)
SC_WHEEL_DS = 24 # rolled distance per wheel-table step (the table spans one revolution), m
N_SC = 25

# scratch [V, N_SCR, Ns] (the kernels read it through its flat view, row r at r Ns)
SCR_FOLD_P = 0     # folded combination of the modal coordinates and their rates, pad layer
                   # (kernels.modal_vtcd.sheet_at_sleepers: k_p q + c_p q', times the layer's normalisation;
                   # N, the sleeper product's input: the table is dimensionless)
SCR_FOLD_H = 1     # the same for the discrete web's force (k_d, c_d; head minus foot), N
SCR_PAD_W = 2      # k_p w + c_p w' of the pad layer at the sleepers, N (its only use: the pad force)
SCR_WEB_F = 3      # discrete web force k_d (w_h - w_f) + c_d (w_h' - w_f') at the sleepers, N
SCR_LOAD_P = 4     # downward point load on the pad layer at sleepers, N
SCR_LOAD_H = 5     # downward point load on the head at sleepers (discrete web), N
SCR_PROJ_P = 6     # projection of SCR_LOAD_P on the folded sine columns, N
SCR_PROJ_H = 7     # same for SCR_LOAD_H
SCR_PAD_F = 8      # pad force (compression positive), N
SCR_EO_D = 9       # work row: the folded combination in the sleeper transform's level order (kernels.modal_rail),
                   # then the load projection in that order
SCR_SUM = 10       # work row: load_i + load_(N-1-i) of the current level of the projection, N
SCR_DIFF = 11      # work row: load_i - load_(N-1-i), the next level's input, N
SCR_FFT_RE = 12    # work rows of an even block run by the FFT (kernels.modal_rail.even_block_fft):
SCR_FFT_IM = 13    #   real and imaginary parts after the pre-twiddles (input order),
SCR_FFT_RE2 = 14   #   and after the base DFTs and the radix-2 stages
SCR_FFT_IM2 = 15
SCR_E_D = 16       # work row: an even block's result (synthesis by the FFT)
N_SCR = 17

# sleeper transform plan (workbench.engine.sleeper_transform): st_lv [n_levels, N_LV] int32 columns
LV_SIZE = 0        # size N_l of the level
LV_EVEN = 1        # offset of its symmetric even block (ceil(N_l/2)^2 values) in st_tab
LV_SEG = 2         # offset of its columns in the work rows (level order)
LV_ODD = 3         # base level: offset of its odd block, then the block's transpose; -1 on the others
LV_FFT = 4         # even block by the FFT: offset of its tables in st_tab (-1: the block is direct)
LV_FFT_ORDER = 5   # ... offset of its input order in st_perm
LV_FFT_BASE = 6    # ... M_b, the odd part of M = N_l / 4 (size of the direct DFTs)
N_LV = 7

# wheel_scr [V, N_WS, 4]
WS_P = 0           # contact force, N
WS_DELTA = 1       # Hertz compression, m
WS_X = 2           # wheel rail coordinate, m
WS_RAIL_Z = 3      # rail (head) displacement under the wheel at the current state, m (modal kernel)
WS_RAIL_A = 4      # rail (head) acceleration under the wheel, modes only, m/s^2 (modal kernel)
WS_FOOT_Z = 5      # foot displacement under the wheel, modes only, m (modal kernel, double beam)
WS_LOCAL = 6       # c P: the rail's local deflection under the wheel that its DOFs do not carry (residual
                   # compliance of the modal rail, interior compliance of the FE element, m/N, times the force), m
WS_LOCAL_REL = 7   # the head-minus-foot part of WS_LOCAL (double beam: c_rel P of the modal rail; the FE
                   # element's interior compliance is the head's alone, so there it equals WS_LOCAL), m
WS_SIN = 8         # sin(pi x_w / L), the first mode's shape under the wheel, this step (modal kernel: computed
WS_COS = 9         # once per step with cos(pi x_w / L) and read by every sine recurrence over the wheels)
WS_AUG_Z = 10      # static-correction displacement under the wheel (set 0 on the head), m (modal kernel:
                   # kernels.modal_augmentation.shapes_at_wheels, with the shapes)
WS_AUG_A = 11      # its acceleration, m/s^2 (kernels.modal_augmentation.augmentation_accelerations)
WS_AUG_FOOT = 12   # the foot's static-correction displacement under the wheel, every set, m (double beam)
N_WS = 13

# diag [V, 10] int32
DG_STATUS = 0      # -1 running, else the step at which divergence was detected
DG_LOSS_STEPS = 1  # 1..4: steps without contact, per wheel
DG_LOSS_EVENTS = 5 # 5..8: contact-loss events, per wheel
DG_LOSS_FLAGS = 9  # bit j set while wheel j is out of contact
N_DG = 10

# outputs, all [V, n_out, ...]
# o_force [V, n_out, 4] N; o_veh [V, n_out, 3, 10] (x, v, a); o_wr [V, n_out, 3, 4]
# (rail disp under wheel m, rail acc under wheel m/s^2, head-foot relative disp m);
# o_obs [V, n_out, 2, n_layers, n_obs] (disp m, acc m/s^2); o_pad [V, n_out, n_obs_sleepers] N
WR_DISP = 0
WR_ACC = 1
WR_REL = 2

# fsc [V, N_FS]: per-variant scalars of the assembled-system (FE rail) kernel
FS_G = 0          # Hertz constant G, m/N^(2/3)
FS_KIND = 1       # head element: 0 = two-node (IIE / Hermite), 1 = order-4 spectral (5 GLL nodes)
FS_SPEED = 2      # vehicle speed, m/s
FS_ETA_X0 = 3     # rail coordinate of the first rail-irregularity sample, m
FS_WHEEL_DS = 4   # rolled distance per wheel-table step, m
FS_LE = 5         # element length, m (node spacing of two-node elements, 4 intervals of spectral ones)
FS_PHI = 6        # IIE shear parameter Phi = 12 EI / (kGA l_e^2) of the head elements (0 for Euler)
FS_HEAD0 = 7      # index of the first head DOF (w of node 0)
FS_NEB = 8        # elements per sleeper bay with their own correction table in cint (1 for two-node elements)
N_FS = 9

DIVERGENCE_FORCE_N = 1.0e8
DIVERGENCE_DISP_M = 1.0


# Taichi 1.7.4's CPU backend cuts the outermost range-for of a kernel into tasks of 512
# consecutive iterations, whatever ti.loop_config(block_dim=...) says (measured, docs/performance.md:
# a loop of N <= 512 heavy iterations runs on one thread; 640 gives 1.25x, 1000 1.93x on two).
# The advance kernels therefore loop over (variant, lane) with CPU_TASK_ITERATIONS lanes per
# variant on the CPU, of which lane 0 does the work: each variant is a task of its own and a batch
# of two or more spreads over the threads. On CUDA one lane (one GPU thread per variant).
# No kernel writes ``a[i] += x`` on an array: Taichi makes an augmented assignment an atomic
# operation unless it proves that every iteration of the parallel loop touches its own elements,
# and in the (variant, lane) loop it cannot (all lanes of a variant index the same elements). The
# kernels write ``a[i] = a[i] + x`` (plain loads and stores; each variant is stepped by lane 0
# alone): the lane loop then ran at 61.6k against the plain loop's 60.9k variant-steps/s on one
# thread (timed in turn in one process), where the atomic adds of the sleeper folds and outputs had
# cost 23 %. tests/test_engine.py refuses an augmented assignment to a subscript in kernels/.
CPU_TASK_ITERATIONS = 512
