-- DAPCF rotor-command bridge for ArduPilot Copter (protocol: python/dapcf/link.py, set-up:
-- docs/vehicle-setup.md).
--
-- The companion computer sends per-rotor thrust setpoints at 200-500 Hz in one MAVLink 2 signed
-- SET_ACTUATOR_CONTROL_TARGET (#139). Stock Copter does not act on #139, so this script is its
-- only consumer:
--   group_mlx = 4, target_system = SYSID_THISMAV, target_component = 0 or 1
--   controls[1..4]  rotor thrust / maximum rotor thrust (at MOT_BAT_VOLT_MAX), 0..1, DAPCF rotor
--                   order (front-right, rear-left, front-left, rear-right = quad-X motors 1..4)
--   controls[5]     sequence number 0..2^24-1, acknowledged as NAMED_VALUE_FLOAT DPC_SEQ on the
--                   channel the command came in on
--   controls[6]     >= 0.5: motors stopped (MOT_PWM_MIN)
--   controls[7]     the vehicle session: this boot's DPC_BOOT, announced once a second as
--                   NAMED_VALUE_FLOAT DPC_BOOT (gcs:send_named_float, signed by ArduPilot)
--   controls[8]     the companion session (integer 1..2^24-1, drawn when the companion starts)
--   time_usec       not read (a companion clock past 2^32 us does not fit a Lua integer here)
--
-- Sessions (docs/link.md): DPC_BOOT counts the script's starts (saved at each), so a command
-- recorded in an earlier boot carries an old number and is refused ("session"), whatever its
-- signature and timestamp. A signed command whose companion session differs from the one in
-- control takes over with its own sequence numbers (a restarted companion starts at 1 again);
-- within a boot the signing timestamp, which must grow on its link, refuses replays.
--
-- What ArduPilot does not do for us, and this script therefore does itself:
-- * ArduPilot hands scripts frames with a bad checksum, unsigned frames (always on USB, and on
--   every channel while ArduPilot has no signing key) and never checks who sent them. So a
--   command counts only if
--     - its MAVLink 2 CRC, computed with #139's crc_extra, holds;
--     - it is signed, and its signature (the first 6 bytes of SHA-256 over key, header, payload,
--       CRC, link id and timestamp) holds under the key in dapcf_mavlink.key beside this script;
--     - its signing timestamp is newer than the last one accepted on its link, and for a link not
--       seen since boot not older than DPC_SIGN_TS (the newest accepted timestamp / 2^24, saved);
--     - it comes from system DPC_SYSID, component DPC_COMPID, and not over USB (channel 0), and
--       over channel DPC_CHAN if that is set;
--     - it carries this boot's session.
--   DPC_BENCH lets unsigned frames (1) and the USB channel (2) through, for bench tests only.
-- * Overrides from set_output_pwm_chan_timeout pass the RC emergency stop, the disarmed state
--   and every mode change; so with the E-stop on, disarmed, or in a flight mode other than
--   DPC_MODE (GUIDED_NOGPS by default; -1 = any: the pilot or a Copter failsafe switching modes
--   takes the motors back) no command is applied; for the E-stop and disarm, live overrides are
--   replaced by MOT_PWM_MIN at once.
-- * Thrust -> PWM is Copter's own motor mapping: the thrust is scaled by the battery's lift_max
--   (resting voltage / MOT_BAT_VOLT_MAX, low-passed at 0.5 Hz) and linearised with MOT_THST_EXPO
--   (negative too), actuator = MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) * throttle, so thrust 0
--   idles at MOT_SPIN_MIN; PWM between MOT_PWM_MIN/MAX, or the throttle channel's RCn_MIN/MAX when
--   those are not set.
--
-- Timing: ArduPilot allows a script SCR_VM_I_COUNT (10 000) Lua VM instructions per run. Checking
-- one signature takes two SHA-256 blocks of about 3 500 instructions each, so a command is
-- verified over two back-to-back runs (the first returns a 0 ms delay): CRC and the first block,
-- then the second block and the motor outputs. Of the commands queued since the last run only the
-- newest that passes the cheap checks is verified (older ones are counted as superseded).
--
-- Each setpoint is written with SRV_Channels:set_output_pwm_chan_timeout, so the override ends by
-- itself DPC_TIMEOUT_MS after the last command even if this script stalls. After DPC_TIMEOUT_MS
-- of silence the failsafe acts: DPC_FS_ACT 0 = LAND mode (the FC's own controllers take the
-- motors back; retried while the mode change fails), 1 = cut (MOT_PWM_MIN, then disarm). A valid
-- command after a LAND failsafe hands control back to the companion (mode restored).
-- Every rejection and failure (failed mode changes, missing motor outputs and a full
-- acknowledgement queue too) is counted by reason and reported in a STATUSTEXT: the first at once,
-- then at most one a second.

assert(math.maxinteger == 0x7fffffff, "dapcf_rotor.lua is written for ArduPilot's Lua (32-bit integers)")

local PARAM_KEY = 77
local GROUP = 4
local MSG_ID = 139
local CRC_EXTRA = 168                 -- SET_ACTUATOR_CONTROL_TARGET's crc_extra (common dialect)
local PAYLOAD_LEN = 43
local STRUCT_LEN = 291                -- mavlink_message_t: 12 header, 264 payload, 2 ck, 13 signature
local CK_AT, SIG_AT = 277, 279        -- 1-based offsets of ck[2] and signature[13] in it
local SIGNED_FLAG = 1                 -- MAVLINK_IFLAG_SIGNED
local ACK_MSG_ID = 251                -- NAMED_VALUE_FLOAT
local SEQ_MOD = 1 << 24
local MODE_LAND = 9
local MOTOR1_FUNCTION = 33
local USB_CHAN = 0                    -- MAVLink channel 0 is SERIAL0, the USB port
local BENCH_UNSIGNED, BENCH_USB = 1, 2
local CANDIDATE_TRIES = 2             -- bounds the payload checks and CRCs per run
local PARAM_REFRESH_MS = 500
local REPORT_MS = 1000
local ANNOUNCE_MS = 1000
local LAND_RETRY_MS = 100
local BATT_FILTER_RC_MS = 1000 / (2 * math.pi * 0.5)   -- Copter filters the voltage at 0.5 Hz
local KEY_FILES = {"/APM/scripts/dapcf_mavlink.key", "./scripts/dapcf_mavlink.key"}

assert(param:add_table(PARAM_KEY, "DPC_", 12), "DPC_ param table")
assert(param:add_param(PARAM_KEY, 1, "ENABLE", 1), "DPC_ENABLE")
assert(param:add_param(PARAM_KEY, 2, "TIMEOUT_MS", 50), "DPC_TIMEOUT_MS")
assert(param:add_param(PARAM_KEY, 3, "FS_ACT", 0), "DPC_FS_ACT")
assert(param:add_param(PARAM_KEY, 4, "ACK", 1), "DPC_ACK")
assert(param:add_param(PARAM_KEY, 5, "SYSID", 42), "DPC_SYSID")
assert(param:add_param(PARAM_KEY, 6, "COMPID", 191), "DPC_COMPID")
assert(param:add_param(PARAM_KEY, 7, "CHAN", -1), "DPC_CHAN")
assert(param:add_param(PARAM_KEY, 8, "BENCH", 0), "DPC_BENCH")
assert(param:add_param(PARAM_KEY, 9, "SIGN_TS", 0), "DPC_SIGN_TS")
assert(param:add_param(PARAM_KEY, 10, "MODE", 20), "DPC_MODE")
assert(param:add_param(PARAM_KEY, 11, "BOOT", 0), "DPC_BOOT")

local byte, sub, unpack, pack, rep = string.byte, string.sub, string.unpack, string.pack, string.rep
local floor, sqrt, ult = math.floor, math.sqrt, math.ult
local tunpack = table.unpack

local M = {}
M.state = "idle"            -- idle | active | failsafe | blocked
M.counts = {}               -- rejections and failures by reason
local reported = {}         -- counts as of the last STATUSTEXT
local last_report_ms = nil
local last_cmd_ms = nil     -- when the last command was applied
local last_override_ms = nil
local last_seq = nil
local prev_mode = nil
local land_pending = false  -- LAND refused, retried every LAND_RETRY_MS
local land_tried_ms = 0
local accepted = 0
local streams = {}          -- link id -> {hi16, lo32} of the last accepted signing timestamp
local ts_floor = 0          -- oldest accepted signing timestamp >> 24 for a new link
local ts_saved = 0
local pending = nil         -- a command between its two verification runs
local boot = 0              -- this boot's session (DPC_BOOT + 1, saved at load)
local companion = nil       -- the companion session in control
local announced_ms = nil
local batt_filt, lift_max, batt_last_ms = 1.0, 1.0, nil
local P = {}                -- parameters, refreshed every PARAM_REFRESH_MS
local params_ms = nil

local function count(reason)
  M.counts[reason] = (M.counts[reason] or 0) + 1
end

local function param_or(name, default)
  local v = param:get(name)
  if v == nil then return default end
  return v
end

local function refresh_params(now)
  P.enable = param_or("DPC_ENABLE", 1)
  P.timeout = floor(param_or("DPC_TIMEOUT_MS", 50))
  P.ack = floor(param_or("DPC_ACK", 1))
  P.sender_sys = floor(param_or("DPC_SYSID", 42))
  P.sender_comp = floor(param_or("DPC_COMPID", 191))
  P.chan = floor(param_or("DPC_CHAN", -1))
  P.bench = floor(param_or("DPC_BENCH", 0))
  P.mode = floor(param_or("DPC_MODE", 20))
  P.sysid = floor(param_or("SYSID_THISMAV", 1))
  P.expo = math.max(-1.0, math.min(1.0, param_or("MOT_THST_EXPO", 0.65)))
  P.spin_min = param_or("MOT_SPIN_MIN", 0.15)
  P.spin_max = param_or("MOT_SPIN_MAX", 0.95)
  P.volt_max = param_or("MOT_BAT_VOLT_MAX", 0)
  P.volt_min = param_or("MOT_BAT_VOLT_MIN", 0)
  P.batt_idx = floor(param_or("MOT_BAT_IDX", 0))
  P.batt_raw = floor(param_or("MOT_OPTIONS", 0)) & 1 == 1
  -- Copter's get_pwm_output_min/max: MOT_PWM_MIN/MAX when both are set and ordered, else the
  -- throttle channel's RC range.
  local pmin, pmax = param_or("MOT_PWM_MIN", 1000), param_or("MOT_PWM_MAX", 2000)
  if not (pmin > 0 and pmax > 0 and pmin < pmax) then
    local thr = floor(param_or("RCMAP_THROTTLE", 3))
    pmin = param_or("RC" .. thr .. "_MIN", 1100)
    pmax = param_or("RC" .. thr .. "_MAX", 1900)
  end
  P.pwm_min, P.pwm_max = floor(pmin), floor(pmax)
  params_ms = now
end

-- Signing key: 64 hex digits (the companion's key file) or 32 raw bytes.
local function read_key()
  for _, path in ipairs(KEY_FILES) do
    local f = io.open(path, "rb")
    if f then
      local data = f:read("a") or ""
      f:close()
      local hex = data:gsub("%s", "")
      if #hex == 64 and not hex:find("[^%x]") then
        return (hex:gsub("..", function(h) return string.char(tonumber(h, 16)) end))
      end
      if #data == 32 then return data end
      return nil, path .. ": not a 32-byte key"
    end
  end
  return nil, "no dapcf_mavlink.key"
end

local key, key_problem = read_key()

-- MAVLink's X.25 CRC (CRC-16/MCRF4XX), a byte at a time through a 256-entry table.
local CRC_TABLE = {}
for x = 0, 255 do
  local t = (x ~ (x << 4)) & 0xff
  CRC_TABLE[x] = (t << 8) ~ (t << 3) ~ (t >> 4)
end

-- CRC over the frame after the magic byte (len .. payload end), then crc_extra.
local function frame_crc(msg, len)
  local b = {byte(msg, 4, 12 + len)}
  local crc = 0xffff
  for i = 1, 9 + len do crc = (crc >> 8) ~ CRC_TABLE[(crc ~ b[i]) & 0xff] end
  return (crc >> 8) ~ CRC_TABLE[(crc ~ CRC_EXTRA) & 0xff]
end

-- SHA-256 (FIPS 180-4) on 32-bit Lua integers: + wraps modulo 2^32 and >> is a logical shift,
-- so no masks are needed. Sixteen rounds are written out with the working variables renamed
-- instead of moved (after 8 rounds the names are back in place), and the message schedule is
-- kept in 16 locals updated in place.
local SHA_K = {
  0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5,
  0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
  0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3,
  0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
  0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc,
  0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
  0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
  0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
  0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13,
  0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
  0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3,
  0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
  0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5,
  0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
  0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208,
  0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
}
local SHA_H0 = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19}
local WORDS16 = ">" .. rep("i4", 16)

local function sha256_block(H, s, at)
  local w0, w1, w2, w3, w4, w5, w6, w7, w8, w9, w10, w11, w12, w13, w14, w15 = unpack(WORDS16, s, at)
  local a, b, c, d, e, f, g, h = H[1], H[2], H[3], H[4], H[5], H[6], H[7], H[8]
  for j = 1, 64, 16 do
    if j > 1 then
      w0 = w0 + (((w1 >> 7) | (w1 << 25)) ~ ((w1 >> 18) | (w1 << 14)) ~ (w1 >> 3)) + w9
        + (((w14 >> 17) | (w14 << 15)) ~ ((w14 >> 19) | (w14 << 13)) ~ (w14 >> 10))
      w1 = w1 + (((w2 >> 7) | (w2 << 25)) ~ ((w2 >> 18) | (w2 << 14)) ~ (w2 >> 3)) + w10
        + (((w15 >> 17) | (w15 << 15)) ~ ((w15 >> 19) | (w15 << 13)) ~ (w15 >> 10))
      w2 = w2 + (((w3 >> 7) | (w3 << 25)) ~ ((w3 >> 18) | (w3 << 14)) ~ (w3 >> 3)) + w11
        + (((w0 >> 17) | (w0 << 15)) ~ ((w0 >> 19) | (w0 << 13)) ~ (w0 >> 10))
      w3 = w3 + (((w4 >> 7) | (w4 << 25)) ~ ((w4 >> 18) | (w4 << 14)) ~ (w4 >> 3)) + w12
        + (((w1 >> 17) | (w1 << 15)) ~ ((w1 >> 19) | (w1 << 13)) ~ (w1 >> 10))
      w4 = w4 + (((w5 >> 7) | (w5 << 25)) ~ ((w5 >> 18) | (w5 << 14)) ~ (w5 >> 3)) + w13
        + (((w2 >> 17) | (w2 << 15)) ~ ((w2 >> 19) | (w2 << 13)) ~ (w2 >> 10))
      w5 = w5 + (((w6 >> 7) | (w6 << 25)) ~ ((w6 >> 18) | (w6 << 14)) ~ (w6 >> 3)) + w14
        + (((w3 >> 17) | (w3 << 15)) ~ ((w3 >> 19) | (w3 << 13)) ~ (w3 >> 10))
      w6 = w6 + (((w7 >> 7) | (w7 << 25)) ~ ((w7 >> 18) | (w7 << 14)) ~ (w7 >> 3)) + w15
        + (((w4 >> 17) | (w4 << 15)) ~ ((w4 >> 19) | (w4 << 13)) ~ (w4 >> 10))
      w7 = w7 + (((w8 >> 7) | (w8 << 25)) ~ ((w8 >> 18) | (w8 << 14)) ~ (w8 >> 3)) + w0
        + (((w5 >> 17) | (w5 << 15)) ~ ((w5 >> 19) | (w5 << 13)) ~ (w5 >> 10))
      w8 = w8 + (((w9 >> 7) | (w9 << 25)) ~ ((w9 >> 18) | (w9 << 14)) ~ (w9 >> 3)) + w1
        + (((w6 >> 17) | (w6 << 15)) ~ ((w6 >> 19) | (w6 << 13)) ~ (w6 >> 10))
      w9 = w9 + (((w10 >> 7) | (w10 << 25)) ~ ((w10 >> 18) | (w10 << 14)) ~ (w10 >> 3)) + w2
        + (((w7 >> 17) | (w7 << 15)) ~ ((w7 >> 19) | (w7 << 13)) ~ (w7 >> 10))
      w10 = w10 + (((w11 >> 7) | (w11 << 25)) ~ ((w11 >> 18) | (w11 << 14)) ~ (w11 >> 3)) + w3
        + (((w8 >> 17) | (w8 << 15)) ~ ((w8 >> 19) | (w8 << 13)) ~ (w8 >> 10))
      w11 = w11 + (((w12 >> 7) | (w12 << 25)) ~ ((w12 >> 18) | (w12 << 14)) ~ (w12 >> 3)) + w4
        + (((w9 >> 17) | (w9 << 15)) ~ ((w9 >> 19) | (w9 << 13)) ~ (w9 >> 10))
      w12 = w12 + (((w13 >> 7) | (w13 << 25)) ~ ((w13 >> 18) | (w13 << 14)) ~ (w13 >> 3)) + w5
        + (((w10 >> 17) | (w10 << 15)) ~ ((w10 >> 19) | (w10 << 13)) ~ (w10 >> 10))
      w13 = w13 + (((w14 >> 7) | (w14 << 25)) ~ ((w14 >> 18) | (w14 << 14)) ~ (w14 >> 3)) + w6
        + (((w11 >> 17) | (w11 << 15)) ~ ((w11 >> 19) | (w11 << 13)) ~ (w11 >> 10))
      w14 = w14 + (((w15 >> 7) | (w15 << 25)) ~ ((w15 >> 18) | (w15 << 14)) ~ (w15 >> 3)) + w7
        + (((w12 >> 17) | (w12 << 15)) ~ ((w12 >> 19) | (w12 << 13)) ~ (w12 >> 10))
      w15 = w15 + (((w0 >> 7) | (w0 << 25)) ~ ((w0 >> 18) | (w0 << 14)) ~ (w0 >> 3)) + w8
        + (((w13 >> 17) | (w13 << 15)) ~ ((w13 >> 19) | (w13 << 13)) ~ (w13 >> 10))
    end
    local k0, k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11, k12, k13, k14, k15 = tunpack(SHA_K, j, j + 15)
    h = h + (((e >> 6) | (e << 26)) ~ ((e >> 11) | (e << 21)) ~ ((e >> 25) | (e << 7)))
      + (g ~ (e & (f ~ g))) + k0 + w0
    d = d + h
    h = h + (((a >> 2) | (a << 30)) ~ ((a >> 13) | (a << 19)) ~ ((a >> 22) | (a << 10)))
      + ((a & b) | (c & (a | b)))
    g = g + (((d >> 6) | (d << 26)) ~ ((d >> 11) | (d << 21)) ~ ((d >> 25) | (d << 7)))
      + (f ~ (d & (e ~ f))) + k1 + w1
    c = c + g
    g = g + (((h >> 2) | (h << 30)) ~ ((h >> 13) | (h << 19)) ~ ((h >> 22) | (h << 10)))
      + ((h & a) | (b & (h | a)))
    f = f + (((c >> 6) | (c << 26)) ~ ((c >> 11) | (c << 21)) ~ ((c >> 25) | (c << 7)))
      + (e ~ (c & (d ~ e))) + k2 + w2
    b = b + f
    f = f + (((g >> 2) | (g << 30)) ~ ((g >> 13) | (g << 19)) ~ ((g >> 22) | (g << 10)))
      + ((g & h) | (a & (g | h)))
    e = e + (((b >> 6) | (b << 26)) ~ ((b >> 11) | (b << 21)) ~ ((b >> 25) | (b << 7)))
      + (d ~ (b & (c ~ d))) + k3 + w3
    a = a + e
    e = e + (((f >> 2) | (f << 30)) ~ ((f >> 13) | (f << 19)) ~ ((f >> 22) | (f << 10)))
      + ((f & g) | (h & (f | g)))
    d = d + (((a >> 6) | (a << 26)) ~ ((a >> 11) | (a << 21)) ~ ((a >> 25) | (a << 7)))
      + (c ~ (a & (b ~ c))) + k4 + w4
    h = h + d
    d = d + (((e >> 2) | (e << 30)) ~ ((e >> 13) | (e << 19)) ~ ((e >> 22) | (e << 10)))
      + ((e & f) | (g & (e | f)))
    c = c + (((h >> 6) | (h << 26)) ~ ((h >> 11) | (h << 21)) ~ ((h >> 25) | (h << 7)))
      + (b ~ (h & (a ~ b))) + k5 + w5
    g = g + c
    c = c + (((d >> 2) | (d << 30)) ~ ((d >> 13) | (d << 19)) ~ ((d >> 22) | (d << 10)))
      + ((d & e) | (f & (d | e)))
    b = b + (((g >> 6) | (g << 26)) ~ ((g >> 11) | (g << 21)) ~ ((g >> 25) | (g << 7)))
      + (a ~ (g & (h ~ a))) + k6 + w6
    f = f + b
    b = b + (((c >> 2) | (c << 30)) ~ ((c >> 13) | (c << 19)) ~ ((c >> 22) | (c << 10)))
      + ((c & d) | (e & (c | d)))
    a = a + (((f >> 6) | (f << 26)) ~ ((f >> 11) | (f << 21)) ~ ((f >> 25) | (f << 7)))
      + (h ~ (f & (g ~ h))) + k7 + w7
    e = e + a
    a = a + (((b >> 2) | (b << 30)) ~ ((b >> 13) | (b << 19)) ~ ((b >> 22) | (b << 10)))
      + ((b & c) | (d & (b | c)))
    h = h + (((e >> 6) | (e << 26)) ~ ((e >> 11) | (e << 21)) ~ ((e >> 25) | (e << 7)))
      + (g ~ (e & (f ~ g))) + k8 + w8
    d = d + h
    h = h + (((a >> 2) | (a << 30)) ~ ((a >> 13) | (a << 19)) ~ ((a >> 22) | (a << 10)))
      + ((a & b) | (c & (a | b)))
    g = g + (((d >> 6) | (d << 26)) ~ ((d >> 11) | (d << 21)) ~ ((d >> 25) | (d << 7)))
      + (f ~ (d & (e ~ f))) + k9 + w9
    c = c + g
    g = g + (((h >> 2) | (h << 30)) ~ ((h >> 13) | (h << 19)) ~ ((h >> 22) | (h << 10)))
      + ((h & a) | (b & (h | a)))
    f = f + (((c >> 6) | (c << 26)) ~ ((c >> 11) | (c << 21)) ~ ((c >> 25) | (c << 7)))
      + (e ~ (c & (d ~ e))) + k10 + w10
    b = b + f
    f = f + (((g >> 2) | (g << 30)) ~ ((g >> 13) | (g << 19)) ~ ((g >> 22) | (g << 10)))
      + ((g & h) | (a & (g | h)))
    e = e + (((b >> 6) | (b << 26)) ~ ((b >> 11) | (b << 21)) ~ ((b >> 25) | (b << 7)))
      + (d ~ (b & (c ~ d))) + k11 + w11
    a = a + e
    e = e + (((f >> 2) | (f << 30)) ~ ((f >> 13) | (f << 19)) ~ ((f >> 22) | (f << 10)))
      + ((f & g) | (h & (f | g)))
    d = d + (((a >> 6) | (a << 26)) ~ ((a >> 11) | (a << 21)) ~ ((a >> 25) | (a << 7)))
      + (c ~ (a & (b ~ c))) + k12 + w12
    h = h + d
    d = d + (((e >> 2) | (e << 30)) ~ ((e >> 13) | (e << 19)) ~ ((e >> 22) | (e << 10)))
      + ((e & f) | (g & (e | f)))
    c = c + (((h >> 6) | (h << 26)) ~ ((h >> 11) | (h << 21)) ~ ((h >> 25) | (h << 7)))
      + (b ~ (h & (a ~ b))) + k13 + w13
    g = g + c
    c = c + (((d >> 2) | (d << 30)) ~ ((d >> 13) | (d << 19)) ~ ((d >> 22) | (d << 10)))
      + ((d & e) | (f & (d | e)))
    b = b + (((g >> 6) | (g << 26)) ~ ((g >> 11) | (g << 21)) ~ ((g >> 25) | (g << 7)))
      + (a ~ (g & (h ~ a))) + k14 + w14
    f = f + b
    b = b + (((c >> 2) | (c << 30)) ~ ((c >> 13) | (c << 19)) ~ ((c >> 22) | (c << 10)))
      + ((c & d) | (e & (c | d)))
    a = a + (((f >> 6) | (f << 26)) ~ ((f >> 11) | (f << 21)) ~ ((f >> 25) | (f << 7)))
      + (h ~ (f & (g ~ h))) + k15 + w15
    e = e + a
    a = a + (((b >> 2) | (b << 30)) ~ ((b >> 13) | (b << 19)) ~ ((b >> 22) | (b << 10)))
      + ((b & c) | (d & (b | c)))
  end
  H[1], H[2], H[3], H[4] = H[1] + a, H[2] + b, H[3] + c, H[4] + d
  H[5], H[6], H[7], H[8] = H[5] + e, H[6] + f, H[7] + g, H[8] + h
end

-- The padded message whose SHA-256 signs a frame: key, header from the magic byte on, payload,
-- ck, link id and timestamp (MAVLink 2 signing).
local function signed_bytes(msg, len)
  local n = 32 + 10 + len + 9
  return key .. sub(msg, 3, 12 + len) .. sub(msg, CK_AT, SIG_AT + 6) .. "\128" .. rep("\0", (55 - n) % 64)
         .. "\0\0\0\0" .. pack(">I4", n * 8)
end

local function finite(x) return x - x == 0 end   -- false for NaN and +-inf

-- The checks on the header, for every frame received: layout, message, channel, signing flag,
-- sender. Returns nil and the reason if one fails.
local function header_ok(msg, chan)
  if type(msg) ~= "string" or #msg ~= STRUCT_LEN then return nil, "layout" end
  local magic, len, incompat, _, _, sysid, compid, msgid = unpack("<BBBBBBBI3", msg, 3)
  if magic ~= 0xFD or msgid ~= MSG_ID or len < 1 or len > PAYLOAD_LEN then return nil, "malformed" end
  if chan == USB_CHAN and P.bench & BENCH_USB == 0 then return nil, "usb" end
  if P.chan >= 0 and chan ~= P.chan then return nil, "channel" end
  if incompat ~= SIGNED_FLAG then
    if incompat ~= 0 then return nil, "malformed" end
    if P.bench & BENCH_UNSIGNED == 0 then return nil, "unsigned" end
  end
  if sysid ~= P.sender_sys or compid ~= P.sender_comp then return nil, "sender" end
  return len
end

-- The checks on the payload, for the newest frames only: addressed to us, finite controls,
-- fractions in [0, 1], an integral sequence number newer than the last (mod 2^24). Returns the
-- command, or nil and the reason.
local function parse_command(msg, chan, len)
  -- MAVLink 2 trims trailing zeros: read the payload through a zero-padded copy.
  local payload = sub(msg, 13, 12 + len) .. rep("\0", PAYLOAD_LEN - len)
  local c1, c2, c3, c4, seqf, off, c7, c8, group, tsys, tcomp = unpack("<xxxxxxxxffffffffBBB", payload)
  if group ~= GROUP or tsys ~= P.sysid or (tcomp ~= 0 and tcomp ~= 1) then return nil, "target" end
  if not (finite(c1) and finite(c2) and finite(c3) and finite(c4) and finite(seqf) and finite(off)
          and finite(c7) and finite(c8)) then
    return nil, "nonfinite"
  end
  if c7 ~= boot then return nil, "session" end
  if c1 < 0 or c1 > 1 or c2 < 0 or c2 > 1 or c3 < 0 or c3 > 1 or c4 < 0 or c4 > 1 then return nil, "range" end
  if seqf < 0 or seqf >= SEQ_MOD or seqf % 1 ~= 0 then return nil, "range" end
  if c8 < 1 or c8 >= SEQ_MOD or c8 % 1 ~= 0 then return nil, "range" end
  local seq, csession = floor(seqf), floor(c8)
  if last_seq ~= nil and csession == companion then   -- a new companion session starts afresh
    local d = (seq - last_seq) % SEQ_MOD
    if d == 0 or d >= SEQ_MOD // 2 then return nil, "stale" end
  end
  return {msg = msg, chan = chan, len = len, signed = byte(msg, 5) == SIGNED_FLAG, seq = seq,
          companion = csession, thrust = {c1, c2, c3, c4}, motors_off = off >= 0.5}
end

-- The signing timestamp (48 bits, 10 us since 2015) as hi16, lo32; newer than its link's last
-- one, and for a link not seen since boot, not older than ts_floor (timestamp >> 24).
local function fresh_timestamp(cmd)
  local link, lo, hi = unpack("<BI4I2", cmd.msg, SIG_AT)
  local last = streams[link]
  if last ~= nil then
    return hi > last[1] or (hi == last[1] and ult(last[2], lo)), link, hi, lo
  end
  return ((hi << 8) | (lo >> 24)) >= ts_floor, link, hi, lo
end

local function note_timestamp(link, hi, lo)
  streams[link] = {hi, lo}
  local coarse = (hi << 8) | (lo >> 24)
  if coarse - 1 > ts_floor then ts_floor = coarse - 1 end
  if coarse > ts_saved then   -- a flash write about every 168 s at most
    ts_saved = coarse
    param:set_and_save("DPC_SIGN_TS", coarse)
  end
end

-- Copter's thrust -> PWM (Thrust_Linearization::thrust_to_actuator and output_to_pwm).
local function thrust_to_pwm(frac)
  local thrust = frac / lift_max            -- the motors library's compensation gain
  if thrust > 1 then thrust = 1 elseif thrust < 0 then thrust = 0 end
  local e = P.expo
  local throttle
  if e == 0 then
    throttle = lift_max * thrust / batt_filt
  else
    local r = (1 - e) * (1 - e) + 4 * e * lift_max * thrust
    if r < 0 then r = 0 end
    throttle = ((e - 1) + sqrt(r)) / (2 * e) / batt_filt
  end
  if throttle > 1 then throttle = 1 elseif throttle < 0 then throttle = 0 end
  local act = P.spin_min + (P.spin_max - P.spin_min) * throttle
  return floor(P.pwm_min + (P.pwm_max - P.pwm_min) * act)   -- Copter truncates to int16
end

-- Copter's update_lift_max_from_batt_voltage, on the script's own clock.
local function update_battery(now)
  local vmax, vmin = P.volt_max, P.volt_min
  local dt = batt_last_ms and (now - batt_last_ms) or 0
  batt_last_ms = now
  local v = nil
  if vmax > 0 and vmin < vmax then
    if P.batt_raw then v = battery:voltage(P.batt_idx) else v = battery:voltage_resting_estimate(P.batt_idx) end
  end
  if v == nil or v < 0.25 * vmin then
    batt_filt, lift_max = 1.0, 1.0
    return
  end
  vmin = math.max(vmin, 0.6 * vmax)
  if v < vmin then v = vmin elseif v > vmax then v = vmax end
  if P.batt_raw then
    batt_filt = v / vmax
  else
    batt_filt = batt_filt + (v / vmax - batt_filt) * (dt / (dt + BATT_FILTER_RC_MS))
  end
  lift_max = batt_filt * (1 - P.expo) + P.expo * batt_filt * batt_filt
end

local function motor_channels()
  local chans = {}
  for i = 1, 4 do
    chans[i] = SRV_Channels:find_channel(MOTOR1_FUNCTION + i - 1)
    if chans[i] == nil then return nil, i end
  end
  return chans
end

local function write_motors(chans, pwms, timeout_ms, now)
  for i = 1, 4 do SRV_Channels:set_output_pwm_chan_timeout(chans[i], pwms[i], timeout_ms) end
  last_override_ms = now
end

local function stop_motors(timeout_ms, now)
  local chans = motor_channels()
  if chans == nil then return end   -- nothing of ours can be on a channel that does not exist
  local pmin = P.pwm_min
  write_motors(chans, {pmin, pmin, pmin, pmin}, timeout_ms, now)
end

local function override_live(now)
  return last_override_ms ~= nil and now - last_override_ms <= P.timeout
end

local function send_ack(chan, seq, now)
  local payload = pack("<I4fc10", now, seq, "DPC_SEQ")
  if not mavlink:send_chan(chan, ACK_MSG_ID, payload) then count("ack_full") end
end

local function apply(cmd, now)
  local chans, missing = motor_channels()
  if chans == nil then
    count("motor" .. missing .. "_missing")
    return
  end
  if M.state == "failsafe" and prev_mode ~= nil then   -- our LAND failsafe: the mode goes back first
    land_pending = false
    if vehicle:get_mode() ~= prev_mode and not vehicle:set_mode(prev_mode) then
      count("mode_restore_failed")
      gcs:send_text(2, "DAPCF: mode " .. prev_mode .. " not restored, companion refused")
      return
    end
    prev_mode = nil
    gcs:send_text(4, "DAPCF: commands back, companion in control")
  end
  local pwms = {}
  for i = 1, 4 do pwms[i] = cmd.motors_off and P.pwm_min or thrust_to_pwm(cmd.thrust[i]) end
  write_motors(chans, pwms, P.timeout, now)
  M.state = "active"
  last_cmd_ms = now
  if cmd.companion ~= companion then   -- verified: the new session takes over
    if companion ~= nil then gcs:send_text(4, "DAPCF: companion session " .. cmd.companion .. " took over") end
    companion = cmd.companion
  end
  last_seq = cmd.seq
  accepted = accepted + 1
  if P.ack > 0 and accepted % P.ack == 0 then send_ack(cmd.chan, cmd.seq, now) end
end

-- E-stop, disarmed, or a flight mode other than DPC_MODE (the pilot or one of Copter's failsafes
-- took over): no command may drive the motors, and our overrides must not outlive it. Our own LAND
-- failsafe is the exception, so that the companion can come back.
local function vehicle_blocks(now)
  local why = nil
  if SRV_Channels:get_emergency_stop() then why = "estop"
  elseif not arming:is_armed() then why = "disarmed"
  elseif P.mode >= 0 and vehicle:get_mode() ~= P.mode and not (M.state == "failsafe" and prev_mode ~= nil) then
    why = "mode"
  end
  if why ~= nil and (M.state == "active" or M.state == "failsafe") then
    -- stopped motors for E-stop and disarm; after a mode change the last setpoint runs out within
    -- DPC_TIMEOUT_MS while Copter's controllers take over (a stop would drop the vehicle)
    if why ~= "mode" and override_live(now) then stop_motors(P.timeout, now) end
    M.state = "blocked"
    prev_mode, land_pending = nil, false
    gcs:send_text(4, "DAPCF: " .. why .. ", companion commands refused")
  end
  return why
end

local function finish_verification(cmd, now)
  local H = cmd.H
  local s1, s2 = unpack(">i4I2", cmd.msg, SIG_AT + 7)
  if H[1] ~= s1 or (H[2] >> 16) ~= s2 then count("signature") return end
  note_timestamp(cmd.link, cmd.ts_hi, cmd.ts_lo)
  local blocked = vehicle_blocks(now)
  if blocked then count(blocked) return end
  apply(cmd, now)
end

-- First half of the verification of the newest frame whose payload and CRC pass (older ones are
-- superseded); returns true when the second SHA-256 block is left for the next run.
local function start_verification(msgs, chans, lens, now)
  local chosen, tries = nil, 0
  for i = #msgs, 1, -1 do
    if chosen ~= nil or tries == CANDIDATE_TRIES then
      count("superseded")
    else
      tries = tries + 1
      local cmd, why = parse_command(msgs[i], chans[i], lens[i])
      if cmd == nil then
        count(why)
      elseif frame_crc(cmd.msg, cmd.len) ~= unpack("<I2", cmd.msg, CK_AT) then
        count("crc")
      else
        chosen = cmd
      end
    end
  end
  if chosen == nil then return false end
  local blocked = vehicle_blocks(now)
  if blocked then count(blocked) return false end
  if not chosen.signed then   -- reaches here only with DPC_BENCH's unsigned bit
    apply(chosen, now)
    return false
  end
  if key == nil then count("no_key") return false end
  local fresh, link, hi, lo = fresh_timestamp(chosen)
  if not fresh then count("replay") return false end
  chosen.link, chosen.ts_hi, chosen.ts_lo = link, hi, lo
  chosen.bytes = signed_bytes(chosen.msg, chosen.len)
  chosen.H = {SHA_H0[1], SHA_H0[2], SHA_H0[3], SHA_H0[4], SHA_H0[5], SHA_H0[6], SHA_H0[7], SHA_H0[8]}
  sha256_block(chosen.H, chosen.bytes, 1)
  if #chosen.bytes == 64 then
    finish_verification(chosen, now)
    return false
  end
  pending = chosen
  return true
end

local function check_timeout(now)
  if M.state == "failsafe" and land_pending then
    if now - land_tried_ms < LAND_RETRY_MS then return end
    land_tried_ms = now
    if vehicle:set_mode(MODE_LAND) then
      land_pending = false
      gcs:send_text(2, "DAPCF: LAND")
    else
      count("land_failed")
    end
    return
  end
  if M.state ~= "active" or now - last_cmd_ms <= P.timeout then return end
  M.state = "failsafe"
  prev_mode = vehicle:get_mode()
  if floor(param_or("DPC_FS_ACT", 0)) == 1 then   -- read now: it may have changed since the refresh
    stop_motors(1000, now)
    if not arming:disarm() then count("disarm_failed") end
    gcs:send_text(2, "DAPCF: command timeout, motors cut")
  elseif vehicle:set_mode(MODE_LAND) then
    gcs:send_text(2, "DAPCF: command timeout, LAND")
  else
    land_pending, land_tried_ms = true, now
    count("land_failed")
    gcs:send_text(2, "DAPCF: command timeout, LAND refused")
  end
end

-- The first rejection or failure at once, then at most one STATUSTEXT a second: the number of new
-- ones and the three most frequent reasons (a STATUSTEXT holds 50 characters).
local function report(now)
  if last_report_ms ~= nil and now - last_report_ms < REPORT_MS then return end
  local new, total = {}, 0
  for reason, n in pairs(M.counts) do
    local d = n - (reported[reason] or 0)
    if d > 0 then
      new[#new + 1] = {reason, d}
      total = total + d
      reported[reason] = n
    end
  end
  if total == 0 then return end
  last_report_ms = now
  table.sort(new, function(x, y) return x[2] > y[2] end)
  local text = "DAPCF " .. total .. ":"
  for i = 1, math.min(3, #new) do text = text .. " " .. new[i][1] .. " " .. new[i][2] end
  gcs:send_text(4, text)
end

function M.update()
  local now = millis():toint()
  if params_ms == nil or now - params_ms >= PARAM_REFRESH_MS then refresh_params(now) end
  if boot > 0 and (announced_ms == nil or now - announced_ms >= ANNOUNCE_MS) then
    announced_ms = now
    gcs:send_named_float("DPC_BOOT", boot)
  end
  if P.enable == 0 then   -- overrides run out by themselves; no failsafe when enabled again
    pending = nil
    M.state, prev_mode, land_pending = "idle", nil, false
    return M.update, 100
  end
  update_battery(now)
  if pending ~= nil then   -- second half of a verification started in the previous run
    local cmd = pending
    pending = nil
    sha256_block(cmd.H, cmd.bytes, 65)
    finish_verification(cmd, now)
    check_timeout(now)
    report(now)
    return M.update, 1
  end
  local msgs, chans, lens = {}, {}, {}
  while true do   -- drain what arrived since the last run
    local msg, chan = mavlink:receive_chan()
    if msg == nil then break end
    local len, why = header_ok(msg, chan)
    if len then
      local n = #msgs + 1
      msgs[n], chans[n], lens[n] = msg, chan, len
    else
      count(why)
    end
  end
  vehicle_blocks(now)
  local again = #msgs > 0 and start_verification(msgs, chans, lens, now)
  check_timeout(now)
  report(now)
  if again then return M.update, 0 end
  return M.update, 1
end

mavlink:init(16, 1)
mavlink:register_rx_msgid(MSG_ID)
if key == nil then gcs:send_text(2, "DAPCF: " .. key_problem .. ", signed commands refused") end
local saved_ts = param:get("DPC_SIGN_TS")
if saved_ts ~= nil then ts_floor, ts_saved = floor(saved_ts), floor(saved_ts) end
boot = floor(param_or("DPC_BOOT", 0)) % (SEQ_MOD - 1) + 1   -- never 0, never a past boot's
if not param:set_and_save("DPC_BOOT", boot) then
  gcs:send_text(2, "DAPCF: DPC_BOOT not saved, commands refused")
  boot = -1    -- no command carries it
end

if DAPCF_TEST then
  M.sha256_block, M.SHA_H0, M.frame_crc = sha256_block, SHA_H0, frame_crc
  M.boot = boot
  return M
end
return M.update, 1
