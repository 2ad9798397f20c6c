<edges>
  <edge id="WT" from="W" to="T" priority="3" numLanes="1" speed="13.89"/>
  <edge id="TE" from="T" to="E" priority="3" numLanes="1" speed="13.89"/>
  <edge id="ET" from="E" to="T" priority="3" numLanes="1" speed="13.89"/>
  <edge id="TW" from="T" to="W" priority="3" numLanes="1" speed="13.89"/>
  <edge id="ST" from="S" to="T" priority="1" numLanes="1" speed="8.33"/>
  <edge id="TS" from="T" to="S" priority="1" numLanes="1" speed="8.33"/>
</edges>
