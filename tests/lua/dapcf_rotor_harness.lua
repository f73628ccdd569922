-- ArduPilot's scripting engine as firmware/ardupilot/dapcf_rotor.lua meets it, for the tests in
-- tests/python/test_lua_script.py. Run it under Lua 5.3 built as ArduPilot builds it
-- (scripts/build-lua32.sh: 32-bit integers and floats).
--
-- What it reproduces (from AP_Scripting's lua_scripts.cpp and lua_bindings.cpp):
-- * the script runs in a sandbox with ArduPilot's libraries only (no os, no debug, no load);
-- * every run (the first one executes the chunk) gets SCR_VM_I_COUNT VM instructions, counted
--   by a count hook; past them the run fails with "Exceeded CPU time" and the script is stopped,
--   as is a script that raises an error. Instructions inside the stubbed bindings are not
--   counted: ArduPilot's bindings are C functions, one CALL each;
-- * the script returns (function, delay_ms) and runs again delay_ms later, on a 1 ms clock;
-- * mavlink:receive_chan hands over whatever was queued, bad checksum or unsigned alike, as the
--   mavlink_message_t bytes; the queue holds mavlink:init's length and drops what does not fit;
-- * set_output_pwm_chan_timeout overrides a channel until its timeout ends, then Copter's own
--   output ("fc") returns; the override wins over the E-stop and the disarmed state;
-- * millis() is a uint32 userdata whose toint() wraps past 2^31 like ArduPilot's;
-- * find_channel may miss a motor, set_mode may refuse, send_chan may find no room.
--
-- Commands on stdin, one per line (numbers in decimal unless noted):
--   PARAM name value            set a parameter (before LOAD: as if stored)
--   WORLD armed|estop 0|1       WORLD volt V      WORLD mode M
--   WORLD modefail M 0|1        WORLD missing motor 0|1      WORLD txfull chan 0|1
--   FILE path hex               a file on the SD card
--   TIME hex                    the clock (ms, uint32) before LOAD
--   LOAD path                   load the script and run its chunk
--   MSG chan hex                queue a received mavlink_message_t
--   ADVANCE ms                  let ms milliseconds pass, running the script when due
--   STATE label                 print the outputs
--   MEM label                   print the Lua heap in use
--   UNITLOAD path               load the script with DAPCF_TEST set (it returns its internals), then
--   SHA hex / CRC hex           its SHA-256 (with the block's instruction count) / frame CRC
-- Printed: "EV <ms hex> <what> ..." for each event (RUN <instructions>, PWM, TEXT, SEND, NVF,
-- MODE, MODEFAIL, DISARM, SAVE, DROP, ERROR) and "STATE <label> <ms hex> <out1..4> <mode> <armed>".

local depth = 0          -- > 0 while a stubbed binding runs: its instructions are not counted
local insn = 0
local limit = 10000
local calls = 0          -- stub calls in the current run, to take out the wrapper's own cost
local wrapper_cost = 0

-- Once over the budget every further instruction fails again, as in ArduPilot, so that a pcall
-- in the script cannot carry on.
local function hook()
  if depth == 0 then
    insn = insn + 1
    if insn > limit then error("Exceeded CPU time", 0) end
  end
end

local pack, unpack_ = table.pack, table.unpack
local function api(f)
  return function(...)
    depth = depth + 1
    calls = calls + 1
    local r = pack(pcall(f, ...))
    depth = depth - 1
    if not r[1] then error(r[2], 2) end
    return unpack_(r, 2, r.n)
  end
end

local W = {now = 0, armed = true, estop = false, mode = 0, volt = 16.8, modefail = {}, missing = {},
           txfull = {}, queue = {}, qcap = 0, overrides = {}, files = {}}
local params = {SYSID_THISMAV = 1, MOT_THST_EXPO = 0.65, MOT_SPIN_MIN = 0.15, MOT_SPIN_MAX = 0.95,
                MOT_SPIN_ARM = 0.10, MOT_PWM_MIN = 1000, MOT_PWM_MAX = 2000, MOT_BAT_VOLT_MAX = 0,
                MOT_BAT_VOLT_MIN = 0, MOT_BAT_IDX = 0, MOT_OPTIONS = 0, RCMAP_THROTTLE = 3,
                RC3_MIN = 1100, RC3_MAX = 1900, SCR_VM_I_COUNT = 10000}
local tables = {}

local function ev(what, ...)
  local parts = {string.format("EV %x %s", W.now, what)}
  for _, v in ipairs({...}) do
    if math.type(v) == "float" then v = string.format("%.9g", v) end
    parts[#parts + 1] = tostring(v)
  end
  print(table.concat(parts, " "))
end

local U32 = {}
U32.__index = U32
local function u32(v) return setmetatable({v = v}, U32) end
function U32.toint(self) return self.v end
function U32.tofloat(self) return (self.v >= 0) and (self.v + 0.0) or (self.v + 4294967296.0) end
U32.__tostring = function(self) return string.format("%u", self.v) end

local function arg_self(tbl, a, ...)
  -- ArduPilot accepts both mavlink.f(x) and mavlink:f(x)
  if a == tbl then return ... end
  return a, ...
end

local env = {}
env.param = {
  add_table = api(function(_, key, prefix, n)
    if tables[key] then return false end
    tables[key] = {prefix = prefix, n = n}
    return true
  end),
  add_param = api(function(_, key, idx, name, default)
    local t = tables[key]
    if t == nil or idx < 1 or idx > t.n then return false end
    local full = t.prefix .. name
    if #full > 16 then return false end
    if params[full] == nil then params[full] = default end
    return true
  end),
  get = api(function(_, name)   -- ArduPilot returns every parameter as a float
    local v = params[name]
    if v == nil then return nil end
    return v + 0.0
  end),
  set = api(function(_, name, v) if params[name] == nil then return false end params[name] = v return true end),
  set_and_save = api(function(_, name, v)
    if params[name] == nil then return false end
    params[name] = v
    ev("SAVE", name, v)
    return true
  end),
}
env.mavlink = {}
env.mavlink.init = api(function(...)
  local q = arg_self(env.mavlink, ...)
  W.qcap = q
end)
env.mavlink.register_rx_msgid = api(function(...)
  local id = arg_self(env.mavlink, ...)
  W.rx_id = id
  return true
end)
env.mavlink.receive_chan = api(function()
  local m = table.remove(W.queue, 1)
  if m == nil then return end
  return m.msg, m.chan, u32(m.t)
end)
env.mavlink.send_chan = api(function(...)
  local chan, msgid, payload = arg_self(env.mavlink, ...)
  if W.txfull[chan] then return false end
  ev("SEND", chan, msgid, (payload:gsub(".", function(c) return string.format("%02x", c:byte()) end)))
  return true
end)
env.gcs = {
  send_text = api(function(_, sev, text)
    sev = math.tointeger(sev)
    assert(sev and sev >= 0 and sev <= 7, "bad argument to send_text")
    ev("TEXT", sev, text)
  end),
  send_named_float = api(function(_, name, v) ev("NVF", name, v) end),
}
env.SRV_Channels = {
  find_channel = api(function(_, fn)
    if fn >= 33 and fn <= 36 and not W.missing[fn - 32] then return fn - 33 end
    return nil
  end),
  set_output_pwm_chan_timeout = api(function(_, chan, pwm, timeout_ms)
    -- the binding takes integers, or floats with an integral value (luaL_checkinteger)
    chan, pwm, timeout_ms = math.tointeger(chan), math.tointeger(pwm), math.tointeger(timeout_ms)
    assert(chan and pwm and timeout_ms and timeout_ms >= 0 and pwm >= 0 and pwm <= 65535,
           "bad argument to set_output_pwm_chan_timeout")
    W.overrides[chan] = {pwm = pwm, untill = W.now + timeout_ms}
    ev("PWM", chan, pwm, timeout_ms)
  end),
  get_emergency_stop = api(function() return W.estop end),
}
env.arming = {
  is_armed = api(function() return W.armed end),
  disarm = api(function() W.armed = false ev("DISARM") return true end),
}
env.vehicle = {
  get_mode = api(function() return W.mode end),
  set_mode = api(function(_, m)
    if W.modefail[m] then ev("MODEFAIL", m) return false end
    W.mode = m
    ev("MODE", m)
    return true
  end),
}
env.battery = {
  voltage = api(function() return W.volt end),
  voltage_resting_estimate = api(function() return W.volt end),
  healthy = api(function() return true end),
  num_instances = api(function() return 1 end),
}
env.millis = api(function() return u32(W.now) end)
env.io = {
  open = api(function(path, mode)
    local data = W.files[path]
    if data == nil then return nil, path .. ": No such file or directory" end
    return {read = function(_, _) return data end, close = function() return true end}
  end),
}
for _, name in ipairs({"assert", "error", "ipairs", "next", "pairs", "pcall", "rawequal", "rawget", "rawlen",
                       "rawset", "select", "setmetatable", "getmetatable", "tonumber", "tostring", "type",
                       "xpcall", "_VERSION"}) do
  env[name] = _G[name]
end
env.math, env.string, env.table, env.utf8 = math, string, table, utf8
setmetatable(env, nil)

-- The wrapper's own counted instructions per stub call, measured against a C function call.
-- Each run is a coroutine of its own with the count hook on it, so the harness is not counted.
local function hooked(f)
  local co = coroutine.create(f)
  debug.sethook(co, hook, "", 1)
  return pack(coroutine.resume(co))
end

local function measure(f)
  insn, calls = 0, 0
  limit = math.maxinteger
  local r = hooked(f)
  assert(r[1], r[2])
  return insn
end
do
  local noop = api(function() end)
  local c_call = measure(function() rawlen("") end)
  local stub_call = measure(function() noop() end)
  wrapper_cost = stub_call - c_call
end

local script_fn, next_run, alive = nil, 0, false
local unit = nil

local function run(f)
  insn, calls = 0, 0
  limit = math.max(math.floor(params.SCR_VM_I_COUNT), 1000)
  local r = hooked(f)
  local used = insn - calls * wrapper_cost
  ev("RUN", used)
  if not r[1] then
    ev("ERROR", tostring(r[2]))
    alive = false
    return
  end
  if r.n == 1 then alive = false return end   -- returned nothing: not rescheduled
  if r.n ~= 3 or type(r[2]) ~= "function" or type(r[3]) ~= "number" then
    ev("ERROR", "bad return")
    alive = false
    return
  end
  script_fn = r[2]
  next_run = W.now + math.floor(r[3])
end

local function due() return alive and next_run - W.now <= 0 end

local function run_due()
  local reruns = 0
  while due() do
    run(script_fn)
    reruns = reruns + 1
    if reruns > 100 then ev("ERROR", "script returns 0 ms forever") alive = false end
  end
end

local function hex2bin(h) return (h:gsub("..", function(c) return string.char(tonumber(c, 16)) end)) end

local function output(chan)
  local o = W.overrides[chan]
  if o ~= nil and o.untill - W.now > 0 then return tostring(o.pwm) end
  return "fc"
end

for line in io.lines() do
  local words = {}
  for w in line:gmatch("%S+") do words[#words + 1] = w end
  local cmd = words[1]
  if cmd == "PARAM" then
    params[words[2]] = tonumber(words[3])
  elseif cmd == "WORLD" then
    local k = words[2]
    if k == "armed" then W.armed = words[3] == "1"
    elseif k == "estop" then W.estop = words[3] == "1"
    elseif k == "volt" then W.volt = tonumber(words[3])
    elseif k == "mode" then W.mode = tonumber(words[3])
    elseif k == "modefail" then W.modefail[tonumber(words[3])] = words[4] == "1"
    elseif k == "missing" then W.missing[tonumber(words[3])] = words[4] == "1"
    elseif k == "txfull" then W.txfull[tonumber(words[3])] = words[4] == "1"
    else error("unknown WORLD " .. k) end
  elseif cmd == "FILE" then
    W.files[words[2]] = hex2bin(words[3] or "")
  elseif cmd == "TIME" then
    W.now = tonumber(words[2], 16)
  elseif cmd == "LOAD" then
    local f = assert(io.open(words[2], "rb"))
    local src = f:read("a")
    f:close()
    local chunk = assert(load(src, "@" .. words[2], "t", env))
    alive = true
    run(chunk)
  elseif cmd == "UNITLOAD" then   -- the script's internals, for unit tests (DAPCF_TEST)
    local f = assert(io.open(words[2], "rb"))
    local src = f:read("a")
    f:close()
    env.DAPCF_TEST = true
    unit = assert(load(src, "@" .. words[2], "t", env))()
  elseif cmd == "SHA" then       -- SHA-256 of the bytes through the script's block function
    local data = hex2bin(words[2] or "")
    local bits = #data * 8
    local padded = data .. "\128" .. string.rep("\0", (55 - #data) % 64) .. string.pack(">I4I4", 0, bits)
    local H = {table.unpack(unit.SHA_H0)}
    local worst = 0
    for at = 1, #padded, 64 do
      local n = measure(function() unit.sha256_block(H, padded, at) end)
      if n > worst then worst = n end
    end
    print(string.format("SHA %08x%08x%08x%08x%08x%08x%08x%08x %d", H[1], H[2], H[3], H[4], H[5], H[6], H[7], H[8],
                        worst))
  elseif cmd == "CRC" then       -- the script's CRC of a mavlink_message_t
    local msg = hex2bin(words[2])
    print(string.format("CRC %04x", unit.frame_crc(msg, msg:byte(4))))
  elseif cmd == "MSG" then
    if #W.queue < W.qcap then
      W.queue[#W.queue + 1] = {chan = tonumber(words[2]), msg = hex2bin(words[3]), t = W.now}
    else
      ev("DROP", words[2])
    end
  elseif cmd == "ADVANCE" then
    run_due()
    for _ = 1, tonumber(words[2]) do
      W.now = W.now + 1
      run_due()
    end
  elseif cmd == "MEM" then        -- Lua heap in use after a full collection [bytes]
    collectgarbage("collect")
    print(string.format("MEM %s %d", words[2] or "", math.floor(collectgarbage("count") * 1024)))
  elseif cmd == "STATE" then
    print(string.format("STATE %s %x %s %s %s %s %d %s", words[2], W.now, output(0), output(1), output(2),
                        output(3), W.mode, tostring(W.armed)))
  elseif cmd ~= nil then
    error("unknown command " .. cmd)
  end
end
