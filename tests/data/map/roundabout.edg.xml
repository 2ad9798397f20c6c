<edges>
  <edge id="inN" from="ON" to="RN" numLanes="1" speed="13.89" priority="1"/>
  <edge id="outN" from="RN" to="ON" numLanes="1" speed="13.89" priority="1"/>
  <edge id="inW" from="OW" to="RW" numLanes="1" speed="13.89" priority="1"/>
  <edge id="outW" from="RW" to="OW" numLanes="1" speed="13.89" priority="1"/>
  <edge id="inS" from="OS" to="RS" numLanes="1" speed="13.89" priority="1"/>
  <edge id="outS" from="RS" to="OS" numLanes="1" speed="13.89" priority="1"/>
  <edge id="inE" from="OE" to="RE" numLanes="1" speed="13.89" priority="1"/>
  <edge id="outE" from="RE" to="OE" numLanes="1" speed="13.89" priority="1"/>
  <edge id="ringEN" from="RE" to="RN" numLanes="1" speed="8.33" priority="2" shape="20.00,0.00 18.48,7.65 14.14,14.14 7.65,18.48 0.00,20.00"/>
  <edge id="ringNW" from="RN" to="RW" numLanes="1" speed="8.33" priority="2" shape="0.00,20.00 -7.65,18.48 -14.14,14.14 -18.48,7.65 -20.00,0.00"/>
  <edge id="ringWS" from="RW" to="RS" numLanes="1" speed="8.33" priority="2" shape="-20.00,0.00 -18.48,-7.65 -14.14,-14.14 -7.65,-18.48 -0.00,-20.00"/>
  <edge id="ringSE" from="RS" to="RE" numLanes="1" speed="8.33" priority="2" shape="-0.00,-20.00 7.65,-18.48 14.14,-14.14 18.48,-7.65 20.00,0.00"/>
</edges>
