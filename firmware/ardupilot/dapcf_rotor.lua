-- DAPCF rotor-command bridge for ArduPilot Copter (issue 9; protocol in python/dapcf/link.py).
--
-- The companion computer sends per-rotor thrust setpoints at 200-500 Hz in one
-- SET_ACTUATOR_CONTROL_TARGET (#139) message, MAVLink 2 signed (set up the key with
-- SETUP_SIGNING; ArduPilot's parser drops unsigned or wrongly signed packets before scripting
-- sees them). Stock Copter does not act on #139, so this script is its only consumer.
--   group_mlx = 4, target_system/component = this vehicle
--   controls[1..4]  rotor thrust / maximum rotor thrust, 0..1, DAPCF rotor order
--                   (front-right, rear-left, front-left, rear-right = quad-X motors 1..4)
--   controls[5]     sequence number 0..2^24-1 (acknowledged as NAMED_VALUE_FLOAT DPC_SEQ)
--   controls[6]     >= 0.5: motors to minimum
-- Each setpoint goes to the motor outputs with SRV_Channels:set_output_pwm_chan_timeout, so the
-- override ends by itself DPC_TIMEOUT_MS after the last command even if this script stalls.
-- After DPC_TIMEOUT_MS of silence the failsafe acts: DPC_FS_ACT 0 = LAND mode (the FC's own
-- controllers take the motors back), 1 = cut (minimum PWM, then disarm). A valid command after
-- a failsafe hands control back to the companion (mode restored).
--
-- Thrust -> PWM follows ArduPilot's thrust curve: thrust = (1-e) u + e u^2 (MOT_THST_EXPO = e),
-- actuator = MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) u, PWM between MOT_PWM_MIN/MAX.

local PARAM_KEY = 77
local GROUP = 4
local MSG_ID = 139
local SEQ_MOD = 16777216
local MODE_LAND = 9
local MOTOR1_FUNCTION = 33

assert(param:add_table(PARAM_KEY, "DPC_", 4), "DPC_ param table")
assert(param:add_param(PARAM_KEY, 1, "ENABLE", 1), "DPC_ENABLE")
assert(param:add_param(PARAM_KEY, 2, "TIMEOUT_MS", 50), "DPC_TIMEOUT_MS")
assert(param:add_param(PARAM_KEY, 3, "FS_ACT", 0), "DPC_FS_ACT")
assert(param:add_param(PARAM_KEY, 4, "ACK", 1), "DPC_ACK")

local function p(name) return param:get(name) end

local M = {}
M.state = "idle"          -- idle | active | failsafe
M.last_cmd_ms = nil
M.last_seq = nil
M.prev_mode = nil
M.accepted = 0
M.rejected = 0
M.outputs = {}            -- last PWM per motor (for tests and logs)

-- Reads a mavlink_message_t as ArduPilot's scripting binding passes it (a string holding the
-- C structure): checksum u16, magic, len, incompat, compat, seq, sysid (u8 or u32 in the
-- MAVLink 2.1 layout of >= 299 bytes), compid, msgid u24, payload (zero-filled past len).
function M.parse(msg)
  if type(msg) ~= "string" or #msg < 13 then return nil end
  local magic = string.byte(msg, 3)
  if magic ~= 0xFD then return nil end
  local len = string.byte(msg, 4)
  local sysid, compid, msgid, ofs
  if #msg >= 299 then
    sysid = string.unpack("<I4", msg, 8)
    compid = string.byte(msg, 12)
    msgid = string.unpack("<I3", msg, 13)
    ofs = 16
  else
    sysid = string.byte(msg, 8)
    compid = string.byte(msg, 9)
    msgid = string.unpack("<I3", msg, 10)
    ofs = 13
  end
  if msgid ~= MSG_ID then return nil end
  -- MAVLink 2 trims trailing zeros: read the payload through a zero-padded copy.
  local payload = string.sub(msg, ofs, ofs + len - 1)
  if #payload < 43 then payload = payload .. string.rep("\0", 43 - #payload) end
  local r = {sysid = sysid, compid = compid, controls = {}}
  local at
  r.time_usec, at = string.unpack("<I8", payload, 1)
  for i = 1, 8 do r.controls[i], at = string.unpack("<f", payload, at) end
  r.group, r.target_system, r.target_component = string.unpack("<BBB", payload, at)
  return r
end

local function finite(x) return x == x and x ~= math.huge and x ~= -math.huge end

-- The acceptance rules (the same as dapcf.link.decode_rotor_command).
function M.valid(r, my_sysid)
  if r == nil or r.group ~= GROUP or r.target_system ~= my_sysid then return false end
  if r.target_component ~= 0 and r.target_component ~= 1 then return false end
  for i = 1, 6 do if not finite(r.controls[i]) then return false end end
  for i = 1, 4 do if r.controls[i] < 0 or r.controls[i] > 1 then return false end end
  local s = r.controls[5]
  if s < 0 or s >= SEQ_MOD or s ~= math.floor(s) then return false end
  if M.last_seq ~= nil then  -- only newer sequence numbers (mod 2^24)
    local d = (math.floor(s) - M.last_seq) % SEQ_MOD
    if d == 0 or d >= SEQ_MOD // 2 then return false end
  end
  return true
end

function M.thrust_to_pwm(frac)
  local e = p("MOT_THST_EXPO") or 0.65
  local u
  if e <= 0 then u = frac else u = (-(1 - e) + math.sqrt((1 - e) ^ 2 + 4 * e * frac)) / (2 * e) end
  local smin, smax = p("MOT_SPIN_MIN") or 0.15, p("MOT_SPIN_MAX") or 0.95
  local pmin, pmax = p("MOT_PWM_MIN") or 1000, p("MOT_PWM_MAX") or 2000
  local act = smin + (smax - smin) * u
  if frac <= 0 then act = 0 end
  return math.floor(pmin + (pmax - pmin) * act + 0.5)
end

local function write_motors(pwms, timeout_ms)
  for i = 1, 4 do
    local chan = SRV_Channels:find_channel(MOTOR1_FUNCTION + i - 1)
    if chan ~= nil then SRV_Channels:set_output_pwm_chan_timeout(chan, pwms[i], timeout_ms) end
    M.outputs[i] = pwms[i]
  end
end

function M.apply(r, now_ms)
  local timeout = math.floor(p("DPC_TIMEOUT_MS"))
  local pwms = {}
  local pmin = p("MOT_PWM_MIN") or 1000
  for i = 1, 4 do
    if r.controls[6] >= 0.5 then pwms[i] = pmin else pwms[i] = M.thrust_to_pwm(r.controls[i]) end
  end
  write_motors(pwms, timeout)
  if M.state == "failsafe" and M.prev_mode ~= nil then
    vehicle:set_mode(M.prev_mode)
    gcs:send_text(4, "DAPCF: commands back, companion in control")
  end
  M.state = "active"
  M.last_cmd_ms = now_ms
  M.last_seq = math.floor(r.controls[5])
  M.accepted = M.accepted + 1
  local ack = math.floor(p("DPC_ACK"))
  if ack > 0 and M.accepted % ack == 0 then gcs:send_named_float("DPC_SEQ", r.controls[5]) end
end

function M.check_timeout(now_ms)
  if M.state ~= "active" then return end
  local timeout = p("DPC_TIMEOUT_MS")
  if now_ms - M.last_cmd_ms <= timeout then return end
  M.state = "failsafe"
  M.prev_mode = vehicle:get_mode()
  if math.floor(p("DPC_FS_ACT")) == 1 then
    local pmin = p("MOT_PWM_MIN") or 1000
    write_motors({pmin, pmin, pmin, pmin}, 1000)
    arming:disarm()
    gcs:send_text(2, "DAPCF: command timeout, motors cut")
  else
    vehicle:set_mode(MODE_LAND)
    gcs:send_text(2, "DAPCF: command timeout, LAND")
  end
end

function M.update()
  if p("DPC_ENABLE") == 0 then return M.update, 100 end
  local my_sysid = math.floor(p("SYSID_THISMAV") or 1)
  for _ = 1, 8 do  -- drain what arrived since the last run
    local msg, _chan, _t = mavlink:receive_chan()
    if msg == nil then break end
    local r = M.parse(msg)
    if M.valid(r, my_sysid) then M.apply(r, millis():toint()) else M.rejected = M.rejected + 1 end
  end
  M.check_timeout(millis():toint())
  return M.update, 1
end

mavlink:init(16, 1)
mavlink:register_rx_msgid(MSG_ID)

if DAPCF_TEST then return M end
return M.update()
