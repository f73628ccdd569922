-- Test harness: runs firmware/ardupilot/dapcf_rotor.lua against a stub of ArduPilot's scripting
-- API. Reads commands on stdin, one per line:
--   MSG <hex of a mavlink_message_t> <now_ms>   queue a received message, then run update()
--   TICK <now_ms>                               run update() with nothing received
--   SET <param> <value>                         set a parameter
-- and prints after each: OUT <pwm1..4> <state> <accepted> <rejected> <mode> <armed> <acks>
local script = arg[1]
local now = 0
local queue = {}
local params = {SYSID_THISMAV = 1, MOT_THST_EXPO = 0.65, MOT_SPIN_MIN = 0.15, MOT_SPIN_MAX = 0.95,
                MOT_PWM_MIN = 1000, MOT_PWM_MAX = 2000}
local pwm = {0, 0, 0, 0}
local mode, armed, acks = 20, true, {}

param = {
  add_table = function(_, _, prefix, _) params._prefix = prefix; return true end,
  add_param = function(_, _, _, name, default) params["DPC_" .. name] = default; return true end,
  get = function(_, name) return params[name] end,
}
mavlink = {
  init = function() end,
  register_rx_msgid = function(_, id) assert(id == 139); return true end,
  receive_chan = function() local m = table.remove(queue, 1); if m then return m, 0, now end return nil end,
}
SRV_Channels = {
  find_channel = function(_, fn) if fn >= 33 and fn <= 36 then return fn - 33 end return nil end,
  set_output_pwm_chan_timeout = function(_, chan, value, _timeout) pwm[chan + 1] = value end,
}
gcs = {send_text = function() end, send_named_float = function(_, name, v) acks[#acks + 1] = name .. "=" .. v end}
vehicle = {set_mode = function(_, m) mode = m; return true end, get_mode = function() return mode end}
arming = {disarm = function() armed = false end}
millis = function() return {toint = function() return now end} end

DAPCF_TEST = true
local M = dofile(script)

local function hex2bin(h) return (h:gsub("..", function(c) return string.char(tonumber(c, 16)) end)) end
for line in io.lines() do
  local cmd, a, b = line:match("^(%S+)%s*(%S*)%s*(%S*)")
  if cmd == "MSG" then
    queue[#queue + 1] = hex2bin(a); now = tonumber(b); M.update()
  elseif cmd == "TICK" then
    now = tonumber(a); M.update()
  elseif cmd == "SET" then
    params[a] = tonumber(b)
  end
  print(string.format("OUT %d %d %d %d %s %d %d %d %s %d", pwm[1], pwm[2], pwm[3], pwm[4], M.state, M.accepted,
                      M.rejected, mode, tostring(armed), #acks))
end
